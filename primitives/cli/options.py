"""Command-line options made from pydantic models: every setting is written once, in its model.

:func:`add_model_options` adds one ``--option`` per field (its description and default in
``--help``, its type and choices from the annotation); :func:`model_from_args` builds the model
from the options that were given. Options not given stay ``None`` and are left out, so the
model's defaults apply, and for a ``pydantic_settings.BaseSettings`` model its environment
variables too (given options win over the environment).

| annotation | option |
| --- | --- |
| ``int``, ``float`` (or ``X | None``) | ``--name VALUE`` of that type |
| ``Literal[...]`` | ``--name {a,b}`` |
| ``bool``, default ``False`` / ``True`` | ``--name`` / ``--no-name`` |
| ``list[str]`` | ``--name VALUE``, repeatable |
| a field with ``json_schema_extra={"flag_const": C}`` | ``--name [VALUE]``: the flag alone gives ``C`` |
| anything else | ``--name VALUE`` as text, converted by the model |
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Collection, Mapping, Sequence
from types import UnionType
from typing import Any, Literal, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel

from primitives.errors import SettingsError

__all__ = ["add_model_options", "given_options", "model_from_args"]

M = TypeVar("M", bound=BaseModel)


def _unwrap(annotation: Any) -> Any:
    """``X`` of ``X | None``; the annotation itself otherwise."""
    if get_origin(annotation) in (Union, UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        return args[0] if len(args) == 1 else annotation
    return annotation


def _argument_type(annotation: Any) -> tuple[Callable[[str], Any], list[str] | None]:
    """The argparse ``type`` and ``choices`` of a (non-bool, non-list) annotation."""
    annotation = _unwrap(annotation)
    if get_origin(annotation) is Literal:
        return str, [str(a) for a in get_args(annotation)]
    if annotation in (int, float):
        return annotation, None
    return str, None


def add_model_options(
    parser: argparse.ArgumentParser,
    model: type[BaseModel],
    title: str,
    aliases: Mapping[str, Sequence[str]] | None = None,
    skip: Collection[str] = (),
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """Add one option per field of ``model`` (but those in ``skip``) to a new group of ``parser``.

    ``aliases`` gives further option strings of a field, e.g. ``{"connect": ["-e"]}``.
    ``defaults`` gives a field the command's own default in place of the model's (an option
    left out then gives it, see :func:`given_options`).
    """
    group = parser.add_argument_group(title)
    for name, field in model.model_fields.items():
        if name in skip:
            continue
        flag = "--" + name.replace("_", "-")
        extra = list((aliases or {}).get(name, ()))
        text = field.description or ""
        annotation = _unwrap(field.annotation)
        if annotation is bool:
            if field.default is True:
                group.add_argument(
                    "--no-" + name.replace("_", "-"),
                    *extra,
                    dest=name,
                    action="store_false",
                    default=None,
                    help=f"turn off: {text}" if text else None,
                )
            else:
                group.add_argument(flag, *extra, dest=name, action="store_true", default=None, help=text)
            continue
        default = field.default_factory() if field.default_factory is not None else field.default  # type: ignore[call-arg]
        own = (defaults or {}).get(name)
        default = own if own is not None else default
        help_text = (text + "; " if text else "") + f"default: {default}"
        if get_origin(annotation) is list:
            (item,) = get_args(annotation) or (str,)
            kind, choices = _argument_type(item)
            group.add_argument(
                flag, *extra, dest=name, action="append", type=kind, choices=choices, default=None, help=help_text
            )
            continue
        kind, choices = _argument_type(annotation)
        schema_extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        if "flag_const" in schema_extra:
            group.add_argument(
                flag, *extra, dest=name, nargs="?", const=schema_extra["flag_const"], type=kind, default=None,
                help=help_text,
            )  # fmt: skip
            continue
        group.add_argument(flag, *extra, dest=name, type=kind, choices=choices, default=own, help=help_text)


def given_options(args: argparse.Namespace, model: type[BaseModel]) -> dict[str, Any]:
    """The fields of ``model`` that were given as options."""
    return {name: getattr(args, name) for name in model.model_fields if getattr(args, name, None) is not None}


def model_from_args(args: argparse.Namespace, model: type[M], what: str, **fixed: Any) -> M:
    """``model`` from the given options (and ``fixed`` values); an invalid value is one clear error.

    Raises
    ------
    SettingsError
        ``invalid <what> settings: ...``, naming the field.
    """
    try:
        return model(**(given_options(args, model) | fixed))
    except ValueError as error:
        raise SettingsError(f"invalid {what} settings: {error}") from None
