"""The command lines' ``--set KEY=VALUE`` option: a :class:`climb_env.EnvSettings` field for every
environment a command makes (``python -m climb_env`` and ``train.py`` alike)."""

from __future__ import annotations

import argparse


def parse_setting(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` of an EnvSettings field; the value read as YAML (numbers, true/false, lists)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (an EnvSettings field), got {text!r}")
    return key.strip(), yaml.safe_load(value)


def add_settings_argument(parser: argparse.ArgumentParser, example: str) -> None:
    """Add the repeatable ``--set`` to ``parser``, its help naming ``example``."""
    parser.add_argument("--set", type=parse_setting, action="append", metavar="KEY=VALUE",
                        help=f"an EnvSettings field for every episode (repeatable), e.g. {example}")


def settings_from(args: argparse.Namespace, **fields) -> dict:
    """The EnvSettings fields of ``--set`` (and ``fields``), checked: a misspelt one fails here, with
    the valid names, before any planning or episode."""
    from climb_env import EnvSettings

    settings = {**fields, **dict(args.set or [])}   # (name, value) pairs, or a mapping from --config
    EnvSettings().replace(**settings)
    return settings
