"""`motorik demo`: for now, the figure-eight study of Table 4.1 on its defaults."""
from __future__ import annotations

import argparse

from . import figure_eight


def add_arguments(parser: argparse.ArgumentParser) -> None:
    figure_eight.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    print("motorik demo: the Panda's hand tracks a figure-eight under the Gauss metrics M^-2, M^-1, I (Table 4.1)")
    return figure_eight.run(args)
