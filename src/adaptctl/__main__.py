"""``python -m adaptctl``: the command line (:func:`adaptctl.cli.main`)."""

import sys

try:
    from adaptctl.cli import main
except KeyboardInterrupt:  # a Ctrl-C while the command line is imported (its first 50 ms)
    sys.stderr.write("interrupted\n")
    sys.exit(130)

sys.exit(main())
