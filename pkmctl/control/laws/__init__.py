"""Learning laws of iterative learning control, one module each (`phase_lead`, `contraction_mapping`,
...): its `KIND` (the `kind` of its config class in `pkmctl.config`), a `LABEL` for people, and
`design(config, response, n_samples)`, which returns a `base.LawDesign`. A new law is a new module
here and a new `LawConfig` subclass; nothing else names it."""
from __future__ import annotations

import importlib
import pkgutil
from functools import cache
from types import ModuleType

from pkmctl.config import LawConfig
from pkmctl.control.laws.base import LawDesign
from pkmctl.control.response import FrequencyResponse


@cache
def law_modules() -> dict[str, ModuleType]:
    """Every law module, by its KIND."""
    found = (importlib.import_module(f"{__name__}.{info.name}") for info in pkgutil.iter_modules(__path__)
             if info.name != "base")
    return {module.KIND: module for module in found}


def label(kind: str) -> str:
    """The law's name for people ("phase lead"); an unknown kind as it is."""
    module = law_modules().get(kind)
    return kind if module is None else module.LABEL


def design_law(config: LawConfig, response: FrequencyResponse, n_samples: int) -> LawDesign:
    """The law of `config` tuned on the measured `response` for trials of `n_samples`."""
    return law_modules()[config.kind].design(config, response, n_samples)
