"""The files of a complete run directory (`lmorph run`), written out here as the tests' own
truth rather than read from lmorph.rundir (a test of the writer must not take its list)."""

RUN_FILES = (
    "config.toml",
    "meta.json",
    "network.json",
    "recording.npz",
    "readout.json",
    "metrics.json",
    "report.html",
    "animation.gif",
    "figures/network.png",
    "figures/trajectory.png",
    "figures/velocities.png",
    "figures/error.png",
)
