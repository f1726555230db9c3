"""`pkmctl init DIR`: a new campaign folder with the default configs (machines/, campaign/,
studies/, sweeps/, the JSON Schemas and the campaign's Make rules), a Makefile and a README; optionally
with the user's own machine preset in place of the default one, or, with a bundled machine's name
(`--machine hsp`), that machine's own campaign (`BUNDLED`). The folder appears whole or not at all."""
from __future__ import annotations

import os
import re
import secrets
import shutil
from pathlib import Path

import pkmctl
from pkmctl.config import MachinePreset
from pkmctl.configio import load_config
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.presets import defaults_folder, shipped_presets

DEFAULT_MACHINE = "palida.yaml"
SUBFOLDERS = ("machines", "campaign", "studies", "sweeps", "schema")
# a bundled machine with a campaign of its own: (its rules, {folder in the campaign: folder of the
# defaults}); the machine's preset alone goes into machines/
BUNDLED = {"hsp": ("hsp_campaign.mk", {"hsp": "hsp", "campaign": "hsp_campaign", "schema": "schema"})}

MAKEFILE = """\
# A pkmctl campaign: `make campaign` runs the whole chain and ends with the report in
# campaign/report/report.html. The rules are in configs/campaign.mk.
PKMCTL ?= pkmctl
SETUP :=
CONFIGS := configs
MACHINE := configs/machines/{machine}
include configs/campaign.mk
"""

README = """\
# pkmctl campaign

Made by `pkmctl init` (pkmctl {version}). The chain

    design-trajectory -> simulate -> identify -> evaluate-feedforward -> ilc-run -> report

runs with `make campaign` (`make -j2 campaign` on two cores); outputs go to `campaign/`, the
report to `campaign/report/report.html`. A changed config reruns only what depends on it.

- `configs/machines/{machine}`: the machine preset ({machine_note}).
- `configs/campaign/`: the trajectories, simulations, identification, feedforward evaluation and
  the report; `configs/studies/`: the learning-control studies. A study added to
  `configs/campaign/report.yaml` must also be listed in CIRCLE_STUDIES or SQUARE_STUDIES (set them
  in the Makefile before the include, or edit `configs/campaign.mk`) so that Make builds it.
- `configs/sweeps/`: studies of many runs (`make sweeps`, on Dask: a local cluster, or the
  scheduler DASK_SCHEDULER_ADDRESS names); tables in `campaign/sweeps/<name>/table.csv`.
- `configs/schema/`: JSON Schemas of every config, for editors.

Every path in a config is relative to that config's file. `pkmctl inspect FILE` describes any
artefact; `pkmctl diff A B` compares two by content.
"""

HSP_README = """\
# pkmctl campaign: the HSP (hydraulic hexapod)

Made by `pkmctl init --machine hsp` (pkmctl {version}). The chain

    design-trajectory -> simulate -> blocked-piston-test -> identify-actuators -> identify
      -> evaluate-actuator-feedforward -> ilc-run (drive-file iteration, phase lead, contraction mapping)
      -> report

runs with `make campaign` (on every core); outputs go to `campaign/`, the report to
`campaign/report/report.html` and `report.pdf`. A changed config reruns only what depends on it.

- `configs/machines/hsp.yaml`: the machine preset (the embedded HSP-like hydraulic hexapod).
- `configs/hsp/`: the trajectories (identification multisine, slow large motions, the standard
  regime `heave_10hz.yaml`, the campaign's road profile `road_demanding.yaml`) and the blocked-piston
  test.
- `configs/campaign/`: the identification runs, the identification of the cylinders and of the
  mechanism, the tracking per controller variant, the learning studies and the report.
- `configs/schema/`: JSON Schemas of every config, for editors.

Every path in a config is relative to that config's file. `pkmctl inspect FILE` describes any
artefact; `pkmctl diff A B` compares two by content.
"""


def bundled_machine(machine: Path | None) -> str | None:
    """The bundled machine `machine` names (`hsp`), or None for none given or a preset file: a value
    that is an existing file, has a folder or ends in .yaml/.yml is a preset file, as before; any
    other value must be a bundled machine's name (PkmConfigError otherwise, listing them)."""
    if machine is None or machine.is_file():
        return None
    text = str(machine)
    if "/" in text or os.sep in text or machine.suffix.lower() in (".yaml", ".yml"):
        return None
    names = shipped_presets()
    if text not in names:
        raise PkmConfigError(f"--machine: unknown machine {text!r}; bundled machines: {', '.join(names)} "
                             "(or give a preset YAML file)")
    return text


def run(folder: Path, machine: Path | None) -> list[Path]:
    """Write the campaign folder `folder` (it must not exist, or be empty); returns the files written."""
    shown, folder = folder, Path(os.path.abspath(folder))
    bundled = bundled_machine(machine)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise PkmUserError(f"cannot create a campaign in {shown}: it exists and is not an empty folder")
    parent = folder.parent
    if not parent.is_dir():
        raise PkmUserError(f"cannot create a campaign in {shown}: folder {parent} does not exist")
    preset_name, note = DEFAULT_MACHINE, "the embedded PaLiDA-like hexapod"
    if bundled is not None:
        preset_name, machine = f"{bundled}.yaml", None
    elif machine is not None:
        load_config(machine, MachinePreset)  # a broken preset is refused before anything is written
        # a name Make can use (no blanks or other specials)
        preset_name = re.sub(r"[^A-Za-z0-9._-]", "_", machine.stem) + ".yaml"
        note = f"copied from {machine}"
    source = defaults_folder()
    staging = parent / f".{folder.name}.{secrets.token_hex(6)}.tmp"
    try:
        staging.mkdir()
    except OSError as err:
        raise PkmUserError(f"cannot create a campaign in {shown}: {err.strerror}") from None
    try:
        configs = staging / "configs"
        rules, folders = BUNDLED.get(bundled, ("campaign.mk", {sub: sub for sub in SUBFOLDERS}))
        for sub, origin in folders.items():
            shutil.copytree(source / origin, configs / sub, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy(source / rules, configs / "campaign.mk")
        if bundled in BUNDLED:  # that machine's campaign: its preset alone
            (configs / "machines").mkdir()
            shutil.copy(source / "machines" / preset_name, configs / "machines" / preset_name)
        if machine is not None:
            (configs / "machines" / DEFAULT_MACHINE).unlink()
            shutil.copy(machine, configs / "machines" / preset_name)
            _rename_machine(configs, preset_name)
        (staging / "Makefile").write_text(MAKEFILE.format(machine=preset_name), encoding="utf-8")
        readme = HSP_README if bundled in BUNDLED else README
        (staging / "README.md").write_text(readme.format(version=pkmctl.__version__, machine=preset_name,
                                                         machine_note=note), encoding="utf-8")
        (staging / ".gitignore").write_text("/campaign/\n", encoding="utf-8")
        if folder.is_dir():  # an empty folder (perhaps the current one) receives the staged contents
            for item in sorted(staging.iterdir()):
                os.replace(item, folder / item.name)
            staging.rmdir()
        else:
            os.replace(staging, folder)
    except OSError as err:
        shutil.rmtree(staging, ignore_errors=True)
        reason = err.strerror
        if reason is None and isinstance(err, shutil.Error) and err.args and err.args[0]:
            reason = str(err.args[0][0][-1])  # the first failed copy of shutil.copytree
        reason = " ".join(str(reason or err).split())
        raise PkmUserError(f"cannot create a campaign in {shown}: {reason[:200]}") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return sorted(p for p in folder.rglob("*") if p.is_file())


def _rename_machine(configs: Path, name: str) -> None:
    """Point every config at the user's preset instead of the default one."""
    for path in sorted(configs.glob("*/*.yaml")):
        text = path.read_text(encoding="utf-8")
        if f"machines/{DEFAULT_MACHINE}" in text:
            path.write_text(text.replace(f"machines/{DEFAULT_MACHINE}", f"machines/{name}"), encoding="utf-8")
