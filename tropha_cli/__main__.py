"""``python -m tropha_cli`` runs the ``tropha`` command."""

from tropha_cli.cli import main

if __name__ == "__main__":
    main()
