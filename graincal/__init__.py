"""graincal: calibrate DEM contact parameters of granular materials.

The application layer: the calibration protocol (``graincal.protocol``), the
setup of a material's virtual tests (``graincal.setup``), the user's lab data
(``graincal.experiments``), reports, the CLI and the embedded default data
(``graincal.data``), the sim-to-real gap diagnosis (``graincal.diagnosis``,
with its effect registry ``graincal.effects`` and twin experiments
``graincal.twin``), composed from ``doe``, ``surrogate``, ``dem`` and
``particles``.
"""

from doe import __version__

from .diagnosis import (Diagnosis, SignatureModel, diagnose, load_observations,
                        maize_observations, save_observations)
from .diagnosis_report import write_diagnosis_report
from .effects import EFFECTS, Effect, apply_effects
from .experiments import (embedded_drop_experiment, embedded_funnel_experiment,
                          load_drop_experiment, load_funnel_experiment, max_relative_error,
                          relative_error_table)
from .protocol import (Calibration, DropTest, FunnelTest, calibrate, calibrate_restitution,
                       response_surface, restitution_sweep, screening, solve_friction,
                       validate)
from .report import report_from_folder, write_report
from .setup import (DEFAULT_PRESET, PRESETS, CalibrationSetup, Preset, get_preset, maize_kernel,
                    maize_setup)
from .twin import build_library, library_configs, load_library, twin_observations

__all__ = [
    "__version__", "Calibration", "CalibrationSetup", "DropTest", "FunnelTest", "PRESETS",
    "DEFAULT_PRESET", "Preset", "get_preset", "calibrate", "calibrate_restitution",
    "embedded_drop_experiment", "embedded_funnel_experiment", "load_drop_experiment",
    "load_funnel_experiment", "maize_kernel", "maize_setup", "max_relative_error",
    "relative_error_table", "report_from_folder", "response_surface", "restitution_sweep",
    "screening", "solve_friction", "validate", "write_report", "Diagnosis", "SignatureModel",
    "diagnose", "load_observations", "maize_observations", "save_observations",
    "write_diagnosis_report", "EFFECTS", "Effect", "apply_effects", "build_library",
    "library_configs", "load_library", "twin_observations",
]
