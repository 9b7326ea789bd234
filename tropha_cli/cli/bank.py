"""``tropha bank``: build an image bank of receiver robots, inspect it, query, track and evaluate."""

from __future__ import annotations

import csv
import logging
import math
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from tropha_cli.cli.common import echo_json, parse_angles, progress_bar
from tropha_cli.errors import DataError, InputError

if TYPE_CHECKING:
    import numpy as np

log = logging.getLogger(__name__)

# Options shared by several subcommands, defined once.
threshold_option = click.option(
    "--threshold",
    type=float,
    default=1.8,
    show_default=True,
    help="Degree of belief (largest / second-largest posterior) to accept an estimate; paper: 1.8.",
)
min_views_option = click.option(
    "--min-views",
    type=click.IntRange(min=1),
    default=2,  # estimate.grid_filter.MIN_VIEWS (not imported here: filterpy takes a second)
    show_default=True,
    help="Images fused before an estimate may be accepted (1: the paper's rule; see README).",
)
settle_option = click.option(
    "--settle/--no-settle",
    "settle_views",
    default=True,
    show_default=True,
    help="Accept only once the images also agree on the viewpoint (within 10 deg), or at the "
    "last image; --no-settle: without that (--min-views 1 --side-odds 0 --no-settle is the "
    "paper's rule).",
)
side_odds_option = click.option(
    "--side-odds",
    "min_side_odds",
    type=click.FloatRange(min=0),
    default=19.0,  # estimate.grid_filter.SIDE_ODDS
    show_default=True,
    help="Accept only once the estimate's side of the receiver (its view and the two beside it) "
    "is this many times as likely as any other side: a receiver that looks alike from two sides "
    "is otherwise taken from the wrong one (0: off; see README).",
)
motion_error_option = click.option(
    "--motion-error-deg",
    type=float,
    default=10.0,
    show_default=True,
    help="Standard deviation of a move around the receiver, degrees (0 = exact moves).",
)
exhaustive_option = click.option(
    "--exhaustive", is_flag=True, help="Verify every bank image (the paper's method; slower)."
)
pattern_option = click.option(
    "--pattern",
    default="{robot}/{angle}.png",
    show_default=True,
    help="Image paths relative to the folder, with the fields {robot} and {angle} (degrees).",
)


def _check_threshold(value: float) -> float:
    if not value >= 1.0:  # also refuses nan
        raise InputError(
            f"--threshold {value:g} is below 1"
            if value < 1.0
            else f"--threshold {value} is not a number",
            hint="the degree of belief is a ratio largest/second-largest >= 1; the paper uses 1.8",
        )
    return value


def _load(bank_path: Path):
    from tropha_cli.bank.store import load_bank

    return load_bank(bank_path)


def _read_query(path: Path, *, skip_unreadable: bool = False):
    """The camera image at ``path``; a missing file is an error, an unreadable one too unless skipped."""
    from tropha_cli.bank.source import read_image

    if not path.is_file():
        raise DataError(
            f"image {path} does not exist" if not path.exists() else f"image {path} is not a file",
            hint="check the image path",
        )
    image = read_image(path)
    if image is None:
        if skip_unreadable:
            log.warning("skipping %s: not a readable image", path)
            return None
        raise DataError(f"{path} is not a readable image", hint="give a PNG, JPEG or TIFF file")
    return image


def _kernel(motion_error_deg: float, spacing_deg: float):
    from tropha_cli.estimate.grid_filter import motion_kernel

    if not (math.isfinite(motion_error_deg) and motion_error_deg >= 0):
        raise InputError(
            f"--motion-error-deg {motion_error_deg:g} is not a non-negative number of degrees",
            hint="give the standard deviation of a move, e.g. 10, or 0 for exact moves",
        )
    return motion_kernel(motion_error_deg, spacing_deg)


def _step_views(step_deg: float, spacing_deg: float) -> int:
    from tropha_cli.estimate.tracking import step_in_views

    try:
        return step_in_views(step_deg, spacing_deg)
    except ValueError as err:
        raise InputError(
            f"--step-deg: {err}", hint=f"use a multiple of {spacing_deg:g} degrees"
        ) from err


@click.group()
def bank() -> None:
    """Image bank of receiver robots: which robot is it, seen from which viewpoint?

    \b
    A bank holds features of each robot type seen from evenly spaced viewpoints (angle 0 = the
    robot's right side, counter-clockwise seen from above, 90 = its front).
    Typical use:
      tropha bank build images/ -o robots.bank          # images/R1/0.png, images/R1/45.png ...
      tropha bank info robots.bank
      tropha bank track robots.bank a.png b.png c.png   # one 45-degree step apart
      tropha bank eval robots.bank labelled/ --angles 0:360:5
    """


@bank.command()
@click.argument("src", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", type=click.Path(path_type=Path), required=True, help="Bank file to write."
)
@pattern_option
@click.option(
    "--angles",
    default=None,
    help="Viewpoints to keep: start:stop:step degrees (ends included) or a list 0,90,180 "
    "[default: all found].",
)
@click.option(
    "--detector",
    type=click.Choice(["sift", "orb"]),
    default="sift",
    show_default=True,
    help="Feature detector: SIFT (accurate) or ORB (fast, binary).",
)
@click.option(
    "--max-features",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Features per image, strongest first (0 = no limit; ORB uses 500).",
)
@click.option(
    "--min-features",
    type=click.IntRange(min=4),
    default=5,
    show_default=True,
    help="Fewer features in a bank image is an error.",
)
def build(
    src: Path,
    output: Path,
    pattern: str,
    angles: str | None,
    detector: str,
    max_features: int,
    min_features: int,
) -> None:
    """Build a bank from the images under SRC.

    \b
    Robot descriptions come from SRC/robots.toml when it exists:
      [robot.R1]
      label = "vacuum robot"
      coil_view_deg = 90      # viewpoint from which the coil side is seen
    Examples:
      tropha bank build demo/ -o demo.bank
      tropha bank build coil-100/ --pattern 'obj{robot}__{angle}.png' --angles 0:360:45 -o coil.bank
    """
    from tropha_cli.bank.build import ViewImage, build_bank
    from tropha_cli.bank.features import DetectorConfig
    from tropha_cli.bank.model import check_even_spacing
    from tropha_cli.bank.source import find_images, load_robots_file, read_image
    from tropha_cli.bank.store import check_writable, refuse_to_overwrite_foreign, save_bank

    if output.is_dir():
        raise InputError(
            f"-o {output} is a folder", hint="give the bank file to write, e.g. -o robots.bank"
        )
    check_writable(output)  # now, not after every feature was extracted
    refuse_to_overwrite_foreign(output)
    wanted = parse_angles(angles, "--angles") if angles else None
    images = find_images(src, pattern, wanted)
    view_angles = sorted(wanted if wanted else {im.angle_deg for im in images})
    try:
        check_even_spacing(view_angles)
    except ValueError as err:
        raise InputError(
            f"{err} in {src}", hint="choose evenly spaced viewpoints with --angles, e.g. 0:360:45"
        ) from err
    names = list(dict.fromkeys(im.robot for im in images))
    robots = load_robots_file(src, names)
    config = DetectorConfig(name=detector, max_features=max_features)
    views = (ViewImage(im.robot, im.angle_deg, read_image(im.path), str(im.path)) for im in images)
    created = datetime.now(timezone.utc).isoformat(timespec="seconds")
    with progress_bar(len(images), "Extracting features") as bar:
        result = build_bank(
            views, robots, view_angles, config, min_features=min_features, created=created,
            progress=lambda _v: bar.update(1),
        )  # fmt: skip
    save_bank(result, output)
    click.echo(
        f"Wrote {output}: {result.n_robots} robots x {result.n_views} viewpoints, "
        f"{len(result.entries)} images, {sum(len(e.features) for e in result.entries)} features ({detector})."
    )


@bank.command()
@click.argument("bank_file", metavar="BANK", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def info(bank_file: Path, as_json: bool) -> None:
    """Show the robots x viewpoints of a bank with their feature counts.

    \b
    Example:
      tropha bank info robots.bank
    """
    from tropha_cli.bank.store import VERSION

    b = _load(bank_file)
    counts = b.feature_counts()
    if as_json:
        echo_json(
            {
                "version": VERSION,
                "created": b.created,
                "detector": b.detector.to_dict(),
                "image_size": list(b.image_size),
                "angles_deg": b.angles_deg,
                "robots": [
                    {
                        "name": r.name,
                        "label": r.label,
                        "coil_view_deg": r.coil_view_deg,
                        "features": [int(c) if c >= 0 else None for c in counts[i]],
                    }
                    for i, r in enumerate(b.robots)
                ],
            }
        )
        return
    click.echo(
        f"{bank_file}: bank format {VERSION}, {b.detector.name} features, created {b.created or '?'}"
    )
    click.echo(
        f"{b.n_robots} robots x {b.n_views} viewpoints ({b.view_spacing_deg:g} deg apart); "
        "features per image (- = missing):"
    )
    width = max(5, *(len(r.name) for r in b.robots))
    click.echo(" " * width + "".join(f"{a:>7g}" for a in b.angles_deg) + "   coil view")
    for i, r in enumerate(b.robots):
        cells = "".join(f"{c:>7d}" if c >= 0 else f"{'-':>7}" for c in counts[i])
        coil = f"{r.coil_view_deg:g}" if r.coil_view_deg is not None else "?"
        click.echo(f"{r.name:<{width}}{cells}   {coil}")


def _state_rows(matcher, scores, likelihood, posterior) -> list[dict[str, Any]]:
    b = matcher.bank
    offsets = matcher.view_offsets(scores, likelihood)
    rows = []
    for r, robot in enumerate(b.robots):
        for v, angle in enumerate(b.angles_deg):
            rows.append(
                {
                    "robot": robot.name,
                    "view_deg": angle,
                    "view_est_deg": float((angle + offsets.offset_deg[r, v]) % 360.0),
                    "inliers": int(scores.inliers[r, v]),
                    "verified": bool(scores.verified[r, v]),
                    "likelihood": float(likelihood[r, v]),
                    "probability": float(posterior[r, v]),
                }
            )
    return rows


@bank.command()
@click.argument("bank_file", metavar="BANK", type=click.Path(path_type=Path))
@click.argument("image", type=click.Path(path_type=Path))
@click.option(
    "--top", type=click.IntRange(min=1), default=5, show_default=True, help="States to show."
)
@threshold_option
@exhaustive_option
@click.option("--json", "as_json", is_flag=True, help="Print JSON with every state.")
def query(
    bank_file: Path, image: Path, top: int, threshold: float, exhaustive: bool, as_json: bool
) -> None:
    """Score one camera IMAGE against every bank state.

    \b
    The score is the number of RANSAC homography inliers (5 px) among FLANN matches that pass
    the ratio test; the likelihood is inliers + 1, the probability its normalisation, and the
    degree of belief the ratio of the two most probable states; "accepted" is the paper's test on
    this image alone (tracking and docking also want --min-views images). Any image size or bit
    depth. Example:
      tropha bank query robots.bank camera.png --top 3
    """
    from tropha_cli.bank.scoring import BankMatcher, likelihood_from_similarity
    from tropha_cli.estimate.grid_filter import GridFilter

    _check_threshold(threshold)
    b = _load(bank_file)
    matcher = BankMatcher(b)
    scores = matcher.score_image(_read_query(image), exhaustive=exhaustive)
    log.info(
        "%s: %d features, %d of %d bank states verified geometrically",
        image,
        scores.n_features,
        int(scores.verified.sum()),
        scores.verified.size,
    )
    lik = likelihood_from_similarity(scores.similarity)
    # The paper's test on one image: no second view, no side odds (they are tracking's)
    grid = GridFilter(b.n_robots, b.n_views, threshold=threshold, min_views=1, min_side_odds=0.0)
    est = grid.update(lik)
    assert grid.posterior is not None
    rows = sorted(
        _state_rows(matcher, scores, lik, grid.posterior), key=lambda row: -row["probability"]
    )
    if as_json:
        echo_json(
            {
                "image": str(image),
                "features": scores.n_features,
                "top": rows[:top],
                "degree_of_belief": est.degree_of_belief,
                "threshold": threshold,
                "accepted": est.accepted,
                "states": rows,
            }
        )
        return
    click.echo(f"{image}: {scores.n_features} features")
    click.echo(f"{'rank':>4}  {'robot':<12}{'view':>6}{'inliers':>9}{'prob':>8}{'view est':>10}")
    for i, row in enumerate(rows[:top], start=1):
        click.echo(
            f"{i:>4}  {row['robot']:<12}{row['view_deg']:>6g}{row['inliers']:>9d}"
            f"{row['probability']:>8.3f}{row['view_est_deg']:>10.1f}"
        )
    verdict = "accepted" if est.accepted else "not accepted: move to the next viewpoint"
    click.echo(f"degree of belief {est.degree_of_belief:.3f} (threshold {threshold:g}): {verdict}")


@bank.command()
@click.argument("bank_file", metavar="BANK", type=click.Path(path_type=Path))
@click.argument("images", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--step-deg",
    type=float,
    default=45.0,
    show_default=True,
    help="Move around the receiver between images, degrees counter-clockwise (negative = clockwise).",
)
@threshold_option
@min_views_option
@side_odds_option
@settle_option
@motion_error_option
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def track(
    bank_file: Path,
    images: tuple[Path, ...],
    step_deg: float,
    threshold: float,
    min_views: int,
    min_side_odds: float,
    settle_views: bool,
    motion_error_deg: float,
    as_json: bool,
) -> None:
    """Fuse IMAGES taken one viewpoint step apart with the grid Bayesian filter.

    \b
    Prints, like the paper's Table 2, the estimate after each image, its degree of belief and
    whether it is accepted (degree of belief at the threshold after at least --min-views
    images, its side --side-odds times as likely as any other, and the images agreeing on the
    viewpoint or no image left), then the continuous viewpoint and how far the images disagree
    on it ("spread"; settled within 10 deg). All images are used; the first accepted step is
    reported. An unreadable image is skipped with a warning: the filter carries its belief over
    that move.
    Example (three images, each 45 degrees further counter-clockwise around the receiver):
      tropha bank track robots.bank step1.png step2.png step3.png --step-deg 45
    """
    from tropha_cli.bank.scoring import BankMatcher
    from tropha_cli.estimate.tracking import track as run_track

    _check_threshold(threshold)
    b = _load(bank_file)
    liks, offsets = _image_evidence(BankMatcher(b), images)
    trace = run_track(
        liks, _step_views(step_deg, b.view_spacing_deg), threshold=threshold,
        min_views=min_views, min_side_odds=min_side_odds,
        kernel=_kernel(motion_error_deg, b.view_spacing_deg), stop_when_accepted=False,
        offsets=offsets, angles_deg=b.angles_deg, settle_views=settle_views,
    )  # fmt: skip
    accepted_at = next((s.step for s in trace if s.accepted), None)
    rows = [_track_row(s, images, b) for s in trace]
    if as_json:
        echo_json(
            {
                "steps": rows,
                "accepted_at_step": accepted_at,
                "threshold": threshold,
                "min_views": min_views,
                "min_side_odds": min_side_odds,
                "settle_views": settle_views,
                "final": rows[-1],
            }
        )
        return
    _print_track(rows, accepted_at, threshold, min_views, min_side_odds)


def _image_evidence(matcher: Any, images: tuple[Path, ...]) -> tuple[list, list]:
    """Each image's likelihood and viewpoint offsets (None for an unreadable image: the filter
    predicts the move and carries its belief on)."""
    from tropha_cli.bank.scoring import likelihood_from_similarity

    liks: list[np.ndarray | None] = []
    offsets: list[Any] = []
    for path in images:
        pixels = _read_query(path, skip_unreadable=True)
        if pixels is None:
            liks.append(None)
            offsets.append(None)
            continue
        scores = matcher.score_image(pixels)
        log.info("%s: %d features, best inliers %d", path, scores.n_features, scores.inliers.max())
        lik = likelihood_from_similarity(scores.similarity)
        liks.append(lik)
        offsets.append(matcher.view_offsets(scores, lik))
    if all(lik is None for lik in liks):
        raise DataError("none of the images is readable", hint="give PNG, JPEG or TIFF files")
    return liks, offsets


def _track_row(s: Any, images: tuple[Path, ...], b: Any) -> dict[str, Any]:
    """One step of the track, as --json gives it."""
    return {
        "step": s.step,
        "image": str(images[s.step - 1]),
        "robot": b.robots[s.robot].name,
        "view_deg": b.angles_deg[s.view],
        "view_est_deg": s.view_deg,
        # None (JSON null) for one image: it cannot disagree with itself
        "view_spread_deg": None if math.isnan(s.view_spread_deg) else s.view_spread_deg,
        "view_settled": s.view_settled,
        "probability": s.probability,
        "degree_of_belief": s.degree_of_belief,
        # None (JSON null) when no other side has any weight left
        "side_odds": None if math.isinf(s.side_odds) else s.side_odds,
        "accepted": s.accepted,
    }


def _print_track(
    rows: list[dict],
    accepted_at: int | None,
    threshold: float,
    min_views: int,
    min_side_odds: float,
) -> None:
    """The track as the paper's Table 2, then what it came to."""
    from tropha_cli.estimate.viewpoint import VIEW_SETTLED_DEG

    click.echo(
        f"{'step':>4}  {'estimate':<20}{'DoB':>8}{'side odds':>11}  accepted  view deg  spread  image"
    )
    for row in rows:
        estimate = f"{row['robot']} / {row['view_deg']:g} deg"
        spread = "-" if row["view_spread_deg"] is None else f"{row['view_spread_deg']:.1f}"
        odds = "inf" if row["side_odds"] is None else f"{row['side_odds']:.1f}"
        click.echo(
            f"{row['step']:>4}  {estimate:<20}{row['degree_of_belief']:>8.3f}{odds:>11}  "
            f"{'yes' if row['accepted'] else 'no':<8}  {row['view_est_deg']:>8.1f}  {spread:>6}  "
            f"{row['image']}"
        )
    if accepted_at is None:
        unmet = _unmet(rows[-1], len(rows), threshold, min_views, min_side_odds)
        click.echo(f"Not accepted: at the last image, {unmet}: take more views.")
        return
    final = next(row for row in rows if row["step"] == accepted_at)
    click.echo(
        f"Accepted at step {accepted_at}: {final['robot']} seen from {final['view_deg']:g} deg "
        f"(continuous estimate {final['view_est_deg']:.1f} deg)."
    )
    spread = final["view_spread_deg"]
    if spread is None:
        click.echo(
            "The viewpoint rests on one image: another view would confirm it (settled: "
            f"two or more images within {VIEW_SETTLED_DEG:g} deg)."
        )
    elif not final["view_settled"]:
        click.echo(
            f"The viewpoint is not settled: the images disagree by {spread:.1f} deg (settled "
            f"within {VIEW_SETTLED_DEG:g} deg). A receiver that looks alike from several "
            "sides does this, as do moves other than --step-deg. Take more views before "
            "trusting the angle."
        )


@bank.command(name="eval")
@click.argument("bank_file", metavar="BANK", type=click.Path(path_type=Path))
@click.argument("query_src", type=click.Path(path_type=Path))
@pattern_option
@click.option(
    "--angles", default=None, help="Query angles, start:stop:step degrees [default: all]."
)
@click.option(
    "--max-steps",
    type=click.IntRange(min=1),
    default=None,
    help="Images fused at most per tracked query [default: a full turn, 360 / step-deg, as "
    "the docking procedure].",
)
@click.option(
    "--step-deg",
    type=float,
    default=45.0,
    show_default=True,
    help="Move between tracked images, degrees.",
)
@threshold_option
@min_views_option
@side_odds_option
@settle_option
@motion_error_option
@exhaustive_option
@click.option(
    "--include-bank-images",
    is_flag=True,
    help="Also query the bank's own images (left out by default: they score 100 %).",
)
@click.option(
    "--csv",
    "csv_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Write one row per query.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def eval_(
    bank_file: Path,
    query_src: Path,
    pattern: str,
    angles: str | None,
    max_steps: int | None,
    step_deg: float,
    threshold: float,
    min_views: int,
    min_side_odds: float,
    settle_views: bool,
    motion_error_deg: float,
    exhaustive: bool,
    include_bank_images: bool,
    csv_path: Path | None,
    as_json: bool,
) -> None:
    """Evaluate a bank on labelled images: single view, tracking, and query time.

    \b
    Every image under QUERY_SRC whose robot is in the bank is a query, except the bank's own
    images (the same file, or the same robot and angle from the same folder), which are left
    out and counted. Single view: the best state against the truth (the bank viewpoint nearest
    the image's angle) and the continuous viewpoint's error in degrees. Tracking: from each
    image, fuse the images at angle + k * step-deg until an estimate is accepted (as the
    docking procedure accepts: degree of belief at the threshold after at least --min-views
    images, its side --side-odds times as likely as any other, and the images agreeing on the
    viewpoint unless --no-settle) or max-steps images were used.
      tropha bank eval coil.bank coil-100/ --pattern 'obj{robot}__{angle}.png' --angles 0:360:5
    """
    from tropha_cli.bank.evaluate import EvalConfig, evaluate, outcome_rows, summarise
    from tropha_cli.bank.source import find_images

    _check_threshold(threshold)
    b = _load(bank_file)
    _step_views(step_deg, b.view_spacing_deg)
    _check_csv(csv_path)  # found out now, not after a long evaluation
    images = find_images(query_src, pattern, parse_angles(angles, "--angles") if angles else None)
    queries = _labelled_queries(b, images, query_src, bank_file)
    excluded: list = []
    if not include_bank_images:
        queries, excluded = _without_bank_images(b, queries, query_src, bank_file)
    config = EvalConfig(
        step_deg=step_deg, max_steps=max_steps, threshold=threshold, min_views=min_views,
        min_side_odds=min_side_odds, kernel=tuple(_kernel(motion_error_deg, b.view_spacing_deg)),
        exhaustive=exhaustive, settle_views=settle_views,
    )  # fmt: skip
    with progress_bar(len(queries), "Scoring queries") as bar:
        outcomes = evaluate(
            b, queries, config, clock=time.perf_counter, progress=lambda _done: bar.update(1)
        )
    summary = summarise(outcomes, len(b.entries), len(excluded))
    if csv_path:
        _write_rows_csv(csv_path, outcome_rows(outcomes))
    if as_json:
        echo_json(summary)
        return
    _print_summary(summary, outcomes, config.track_images)


def _without_bank_images(b: Any, queries: list, query_src: Path, bank_file: Path) -> tuple:
    """The queries that are not images of the bank, and those that are (left out, counted)."""
    from tropha_cli.bank.evaluate import split_bank_images

    queries, excluded = split_bank_images(b, queries, query_src)
    log.info("left out %d queries that are bank images", len(excluded))
    if not queries:
        raise DataError(
            f"every query under {query_src} is an image of the bank {bank_file}",
            hint="evaluate on views the bank was not built from, "
            "or pass --include-bank-images to score them anyway",
        )
    return queries, excluded


def _check_csv(csv_path: Path | None) -> None:
    if csv_path is None:
        return
    if csv_path.is_dir():
        raise InputError(
            f"--csv {csv_path} is a folder", hint="give the CSV file to write, e.g. --csv rows.csv"
        )
    from tropha_cli.bank.store import check_writable

    check_writable(csv_path, what="--csv", option="--csv")


def _write_rows_csv(csv_path: Path, rows: list[dict]) -> None:
    from tropha_cli.atomic import atomic_write

    with atomic_write(csv_path, "w", what="--csv", option="--csv") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _labelled_queries(b: Any, images: list, query_src: Path, bank_file: Path) -> list:
    """The readable images of the bank's robots, labelled with robot and angle."""
    from tropha_cli.bank.evaluate import LabelledImage
    from tropha_cli.bank.source import read_image

    queries = []
    foreign = 0
    for im in images:
        robot = b.robot_index(im.robot)
        if robot is None:
            foreign += 1
            continue
        pixels = read_image(im.path)
        if pixels is None:
            log.warning("skipping %s: not a readable image", im.path)
            continue
        queries.append(LabelledImage(robot, im.angle_deg, pixels, str(im.path)))
    if foreign:
        log.info("ignored %d images of robots that are not in the bank", foreign)
    if not queries:
        raise DataError(
            f"no image under {query_src} shows a robot of the bank {bank_file}",
            hint="robot names in the query paths must match the bank's (see 'tropha bank info')",
        )
    return queries


def _print_summary(summary: dict, outcomes, max_steps: int) -> None:
    from collections import Counter

    sv, tr, tm = summary["single_view"], summary["tracking"], summary["timing"]
    click.echo(
        f"{summary['queries']} queries against {summary['bank_images']} bank images "
        f"({summary['excluded_bank_images']} bank images left out)"
    )
    click.echo(
        f"single view : type {sv['type_accuracy']:.3f}   type+view {sv['view_accuracy']:.3f}   "
        f"view error median {_deg(sv['view_error_deg_median'])}, p95 {_deg(sv['view_error_deg_p95'])}"
    )
    click.echo(
        f"tracking    : type {tr['type_accuracy']:.3f}   type+view {tr['accuracy']:.3f} "
        f"(near bank viewpoints {_fraction(tr['near_grid_accuracy'])})   "
        f"view error median {_deg(tr['view_error_deg_median'])}, p95 {_deg(tr['view_error_deg_p95'])}; "
        f"mean {tr['mean_steps']:.2f} of at most {max_steps} images"
    )
    st = tr["settled"]
    click.echo(
        f"  settled   : {_fraction(st['fraction'])} of the right types' tracks had images agreeing "
        f"on the viewpoint; their view error median {_deg(st['view_error_deg_median'])}, "
        f"p95 {_deg(st['view_error_deg_p95'])}"
    )
    click.echo(
        f"query time  : median {tm['query_ms_median']:.1f} ms, p95 {tm['query_ms_p95']:.1f} ms"
    )
    wrong_type = Counter((o.robot_true, o.single_robot) for o in outcomes if not o.type_correct)
    view_offsets = Counter(
        ((o.single_view_deg - o.view_true_deg + 180) % 360) - 180
        for o in outcomes
        if o.type_correct and not o.view_correct
    )
    if wrong_type:
        click.echo(
            "most confused types (true -> estimated): "
            + ", ".join(f"{t}->{e} x{n}" for (t, e), n in wrong_type.most_common(5))
        )
    if view_offsets:
        click.echo(
            "nearest-view errors of right types (offset deg x count): "
            + ", ".join(f"{off:+g} x{n}" for off, n in sorted(view_offsets.items()))
        )


def _deg(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} deg"


def _fraction(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _unmet(last: dict, images: int, threshold: float, min_views: int, min_side_odds: float) -> str:
    """What kept the last estimate of ``bank track`` from being accepted, for people."""
    from tropha_cli.estimate.viewpoint import VIEW_SETTLED_DEG

    unmet = []
    if last["degree_of_belief"] < threshold:
        unmet.append(f"its degree of belief {last['degree_of_belief']:.2f} < {threshold:g}")
    if images < min_views:
        unmet.append(f"{images} image(s) < the {min_views} needed")
    odds = last["side_odds"]
    if odds is not None and odds < min_side_odds:
        unmet.append(f"its side only {odds:.1f} times as likely as any other (< {min_side_odds:g})")
    if not unmet:
        unmet.append(
            "its images do not agree on the viewpoint yet (spread above the settled "
            f"{VIEW_SETTLED_DEG:g} deg)"
        )
    return " and ".join(unmet)
