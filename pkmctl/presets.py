"""The machine presets pkmctl ships (`configs/machines/*.yaml`, installed as `pkmctl.defaults`) and
`load_preset`, which gives one as a validated `MachinePreset`."""
from __future__ import annotations

from pathlib import Path

import pkmctl
from pkmctl.config import MachinePreset
from pkmctl.configio import load_config
from pkmctl.errors import PkmUserError


def defaults_folder() -> Path:
    """The default configs: shipped in the package (pkmctl/defaults/, from the wheel), or, in an
    editable install, the checkout's configs/ folder."""
    package = Path(pkmctl.__file__).resolve().parent
    for folder in (package / "defaults", package.parent / "configs"):
        if (folder / "campaign.mk").is_file():
            return folder
    raise PkmUserError("the default configs are not installed with this pkmctl (no pkmctl.defaults package and "
                       "no configs/ folder beside the package); reinstall pkmctl")


def shipped_presets() -> list[str]:
    """Names of the presets shipped with pkmctl (`palida`, ...)."""
    return sorted(p.stem for p in (defaults_folder() / "machines").glob("*.yaml"))


def load_preset(preset: str | Path) -> MachinePreset:
    """A machine preset: a shipped one by name (`"palida"`, the embedded hexapod) or a YAML file.
    Raises PkmConfigError with every problem of the file, located.

    >>> import pkmctl
    >>> pkmctl.load_preset("palida").controller.sample_time
    0.001
    """
    if isinstance(preset, str) and "/" not in preset and not preset.endswith((".yaml", ".yml")):
        names = shipped_presets()
        if preset not in names:
            raise ValueError(f"no shipped preset {preset!r}; shipped: {', '.join(names)} (or give a YAML file)")
        return load_config(defaults_folder() / "machines" / f"{preset}.yaml", MachinePreset)
    return load_config(Path(preset), MachinePreset)
