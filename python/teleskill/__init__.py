"""teleskill from Python: NumPy arrays in and out, over the library's C ABI (cffi, ABI mode).

    import numpy as np, teleskill
    model = teleskill.Model.panda()
    dyn = teleskill.Dynamics(model)
    dyn.pipeline(q, dq)
    M, lam, nt = dyn.mass_matrix, dyn.task_inertia, dyn.nullspace_t

Errors raise teleskill.TeleskillError (with .status and the library's message); bad sizes and
NaN inputs are refused before anything is computed.

Threads: the stateful objects (Controller, Simulator, Bridge, TeleopMapping, SpaceMouse,
Dynamics, every filter, Dmp, Sequence, BehaviorTree, Correction, ForceDmp, and the config views)
are not thread-safe: use one object per thread or your own lock. cffi releases the GIL during
every C call, so two Python threads stepping the same object would race inside the library
(memory corruption, not just wrong numbers); no lock is taken for you on the 1 kHz path.
Immutable objects (Skill, ForceSkill) and a Model that is not being modified may be shared;
SkillLibrary may be read concurrently but `insert`/`remove` need exclusive access.
"""
from ._core import TeleskillError, constants, ffi, lib, version
from .control import *  # noqa: F401,F403
from .control import __all__ as _control_all
from .dynamics import *  # noqa: F401,F403
from .dynamics import __all__ as _dynamics_all
from .filters import *  # noqa: F401,F403
from .filters import __all__ as _filters_all
from .lcm import *  # noqa: F401,F403
from .lcm import __all__ as _lcm_all
from .policy_runtime import *  # noqa: F401,F403
from .policy_runtime import __all__ as _policy_all
from .robot import *  # noqa: F401,F403
from .robot import __all__ as _robot_all
from .skills import *  # noqa: F401,F403
from .skills import __all__ as _skills_all
from .teleop import *  # noqa: F401,F403
from .teleop import __all__ as _teleop_all

__all__ = ["TeleskillError", "version", "constants", "ffi", "lib", *_dynamics_all, *_control_all, *_filters_all, *_skills_all, *_robot_all, *_teleop_all, *_lcm_all, *_policy_all]
