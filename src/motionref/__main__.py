"""``python -m motionref``: the command line."""

from motionref.cli import main

main()
