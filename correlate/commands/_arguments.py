"""Command-line arguments shared by the commands that fit a campaign (calibrate, diagnose, add-effect)."""

from __future__ import annotations


def add_fit_arguments(p, *, free_help: str, channel_help: str = "fit only these channels") -> None:
    """Add ``--free``, ``--channel``, ``--store`` and ``--stride`` to the parser ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    free_help : str
        What ``--free`` means for this command.
    channel_help : str
        What ``--channel`` means for this command.
    """
    p.add_argument("--free", action="append", default=[], metavar="PARAM", help=free_help)
    p.add_argument("--channel", action="append", dest="channels", metavar="NAME", help=channel_help)
    p.add_argument("--store", help="store file (default: the campaign's store)")
    p.add_argument("--stride", type=int, default=1, help="use every N-th measured sample (speed)")
