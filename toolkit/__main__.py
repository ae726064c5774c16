"""``python -m toolkit``: the command-line interface."""
from .cli import console

console()
