"""The wire formats both sides speak: Grbl's lines, numbers and error tables (``grbl``), the
Create 2 Open Interface (``create2_oi``), a charger's CAN frames resolved from its DBC
(``charger_config``, ``charger_frames``). The drivers (``hw/``) and the simulators (``sim/``)
import these; neither imports the other."""
