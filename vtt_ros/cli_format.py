"""The help layout shared by the project's command-line tools (stdlib only: building a parser imports nothing
else, so ``--help`` stays fast)."""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """argparse's ArgumentDefaultsHelpFormatter (``(default: X)`` after each option's help), without the
    defaults that say nothing (None, False of a flag, an empty string or list, a required option), and with the
    description's paragraphs and lists kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        default = action.default
        empty = default is None or default is False or (isinstance(default, (str, list, tuple)) and not default)
        if empty or default is argparse.SUPPRESS or action.required:
            return action.help
        return super()._get_help_string(action)
