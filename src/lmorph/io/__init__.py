"""Files and run directories, apart from the domain values: the bounded reader and the atomic
writer (:mod:`lmorph.io.fileio`), TOML reading and file kinds (:mod:`lmorph.io.tomlio`),
validation messages that name file and key (:mod:`lmorph.io.validation`), run directories
(:mod:`lmorph.io.rundir`) and the run's HTML report (:mod:`lmorph.io.report`)."""
