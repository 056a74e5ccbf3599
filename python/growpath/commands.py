"""The texts of the command line's top level, read by both ``growpath.__main__`` (which answers
``--version`` and ``--help`` without importing the CLI) and ``growpath.cli``: one source, no
imports."""

#: What the command does, its exit statuses and its commands with their help lines.
DESCRIPTION = "Global search for the optimal geometric path of a robot arm amid obstacles (Park 1997)."
EXIT_STATUS_HELP = ("exit status: 0 a path found (batch: every task ok); 1 no path found (solve, demo: results, viewer "
                    "and report still written, with the best candidate marked as failed and its violations; batch: a "
                    "task not converged, failed or in error); 2 bad input (one line on stderr, nothing written)")
EPILOG = "growpath COMMAND --help shows the options of a command; " + EXIT_STATUS_HELP + "."
COMMANDS = (
    ("solve", "search a problem file (TOML) for its optimal path"),
    ("demo", "run the paper's example (section 5), no file needed"),
    ("retime", "time-optimal motion along every path of a results file"),
    ("batch", "many problems at once, on all cores or a Ray cluster"),
    ("bench", "run the benchmark suite, print one table"),
    ("plot", "figures, viewer.html and report.html of a results file"),
    ("export", "resample a path for a controller (CSV, JSON, YAML)"),
)
