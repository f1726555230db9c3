"""pkmctl: identification and learning control of a hexapod (library and CLI)."""

__version__ = "0.1.0"

# Small-matrix work is single-threaded (docs/conventions.md, numerics): threaded BLAS on these small solves is
# far slower on a shared machine. Set before numpy loads; a user's own setting wins.
import os as _os

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

# The library's stages, loaded on first use (the CLI's start-up does not pay for them).
_EXPORTS = {
    # machine presets and trajectory specifications
    "load_preset": "pkmctl.presets",
    "MachinePreset": "pkmctl.config",
    "build_machine": "pkmctl.presets",
    "Machine": "pkmctl.machine.machine",
    "CircleSpec": "pkmctl.trajectory.spec",
    "SquareSpec": "pkmctl.trajectory.spec",
    "FourierSpec": "pkmctl.trajectory.spec",
    "SineSweepSpec": "pkmctl.trajectory.spec",
    "RoadSpec": "pkmctl.trajectory.spec",
    "vibration_sine": "pkmctl.trajectory.vibration",
    "ExcitationSpec": "pkmctl.config",
    # the stages and their results
    "design_trajectory": "pkmctl.trajectory.design",
    "TrajectoryDesign": "pkmctl.trajectory.design",
    "simulate": "pkmctl.plant.simulate",
    "RunSettings": "pkmctl.plant.simulate",
    "SimulationResult": "pkmctl.plant.simulate",
    "SafetyTrip": "pkmctl.plant.simulate",
    "identify": "pkmctl.identification.stage",
    "LoggedRun": "pkmctl.identification.stage",
    "Identification": "pkmctl.identification.stage",
    "identify_actuators": "pkmctl.identification.hydraulic",
    "ActuatorIdentification": "pkmctl.identification.hydraulic",
    "identify_force_equation": "pkmctl.identification.hydraulic",
    "ForceEquation": "pkmctl.identification.hydraulic",
    "validate_actuators": "pkmctl.identification.hydraulic",
    "blocked_piston_test": "pkmctl.plant.blocked_piston",
    "HydraulicRecord": "pkmctl.layouts.measurement",
    "ChamberFitConfig": "pkmctl.config",
    "BlockedPistonConfig": "pkmctl.config",
    "feedforward": "pkmctl.control.feedforward",
    "actuator_feedforward": "pkmctl.control.hydraulic_feedforward",
    "evaluate_feedforward": "pkmctl.control.evaluation",
    "evaluate_hydraulic_feedforward": "pkmctl.control.hydraulic_evaluation",
    "FeedforwardEvaluation": "pkmctl.control.evaluation",
    "learn": "pkmctl.control.learning_run",
    "LearningRun": "pkmctl.control.learning_run",
    # learning control on a machine reached through files (docs/real-machine.md)
    "multisine_runs": "pkmctl.control.response",
    "response_from_runs": "pkmctl.control.response",
    "FrequencyResponse": "pkmctl.control.response",
    "ilc_design": "pkmctl.control.learning_step",
    "ilc_step": "pkmctl.control.learning_step",
    "StepResult": "pkmctl.control.learning_step",
    "TrialHistory": "pkmctl.control.learning_step",
    # sweeps of many runs on Dask (docs/sweeps.md)
    "run_sweep": "pkmctl.sweep",
    "SweepResult": "pkmctl.sweep",
    # the options of the stages (the config sections, with their defaults and bounds)
    "FeedbackConfig": "pkmctl.config",
    "IntegratorConfig": "pkmctl.config",
    "FaultsConfig": "pkmctl.config",
    "ModelConfig": "pkmctl.config",
    "DerivativeConfig": "pkmctl.config",
    "EstimatorConfig": "pkmctl.config",
    "LearningConfig": "pkmctl.config",
    # records the stages exchange, and the artefact readers
    "TrajectoryRecord": "pkmctl.layouts.trajectory",
    "MeasurementRecord": "pkmctl.layouts.measurement",
    "read_trajectory": "pkmctl.layouts.trajectory",
    "read_measurement": "pkmctl.layouts.measurement",
    "read_hydraulic_measurement": "pkmctl.layouts.measurement",
    "read_identified": "pkmctl.layouts.parameters",
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'pkmctl' has no attribute {name!r}")
