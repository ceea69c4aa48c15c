"""
The one source of robot facts: the robot models, the goal tolerance and the status codes.

Every layer (core, sim, train, eval, the nodes), every program and every test takes a robot's
radius, its speed limits, the arrival radius and the meaning of a status code from here; a
literal ``0.105`` or a second ``REACHED = ...`` elsewhere is a bug waiting for the day the two
disagree.

* :class:`RobotSpec` (a disc and its velocity limits) and the named Turtlebot3 models in
  :data:`ROBOT_MODELS`, looked up with :func:`robot_spec` (``robot_model: burger | waffle |
  waffle_pi``; :func:`model_from_env` reads ``TURTLEBOT3_MODEL`` as ROBOTIS' launch files do);
* :data:`GOAL_TOLERANCE`: the arrival radius shared by the navigator, the simulator and the fake
  world;
* :class:`RobotState`: a simulated robot's state in an episode (the simulator's ``status``
  tensor, the evaluation's metrics, the traces saved as JSON use these numbers);
* :class:`DecisionStatus`: what the navigator decided in one tick (``Decision.status``).

The two enums share no member name, so ``RobotState.REACHED`` (1, the simulator's final state)
cannot be confused with ``DecisionStatus.AT_GOAL`` (3, "within the goal tolerance: stop").

Pure Python: imports nothing beyond the standard library, so any module may import it.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math

GOAL_TOLERANCE = 0.2  # [m] a robot whose centre is this close to its goal has arrived


@dataclass(frozen=True)
class RobotSpec:
    """
    A robot's disc and velocity limits (Turtlebot3 burger by default).

    Linear velocity is clipped to ``[0, max_lin_vel]``: the follower never reverses
    (``docs/design.md``), so the simulator does not model reversing either.
    """

    radius: float = 0.105  # R_s [m]
    max_lin_vel: float = 0.22  # [m/s]
    max_ang_vel: float = 2.84  # [rad/s]

    def __post_init__(self) -> None:
        for name in ('radius', 'max_lin_vel', 'max_ang_vel'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(
                    f'{type(self).__name__}.{name} must be a finite number > 0, got {value!r}')

    @classmethod
    def burger(cls) -> RobotSpec:
        """Turtlebot3 burger (:data:`BURGER`)."""
        return BURGER

    @classmethod
    def waffle(cls) -> RobotSpec:
        """Turtlebot3 waffle pi (:data:`WAFFLE_PI`)."""
        return WAFFLE_PI


#: Turtlebot3 burger: R_s = 0.105 m (the ROBOT_RADIUS of ROBOTIS' burger firmware,
#: turtlebot3_burger.h), 0.22 m/s, 2.84 rad/s (its MAX_LINEAR / MAX_ANGULAR_VELOCITY).
BURGER = RobotSpec(radius=0.105, max_lin_vel=0.22, max_ang_vel=2.84)

#: Turtlebot3 waffle pi: 0.26 m/s, 1.82 rad/s. Its footprint is 281 x 306 mm, whose half-diagonal
#: is sqrt(0.1405^2 + 0.153^2) = 0.208 m; the disc that covers it, rounded up to the next
#: centimetre plus a centimetre of margin, is 0.22 m, the ROBOT_RADIUS of ROBOTIS' own waffle
#: firmware (turtlebot3_waffle.h: 0.220 m) and the radius neighbours are inflated by.
WAFFLE_PI = RobotSpec(radius=0.22, max_lin_vel=0.26, max_ang_vel=1.82)

#: Turtlebot3 waffle (the camera-less predecessor of the waffle pi): the same chassis, motors
#: and firmware limits (turtlebot3_waffle.h serves both), so the same numbers.
WAFFLE = WAFFLE_PI

#: Named models for the ``robot_model`` parameter (``custom`` means: take the explicit
#: ``robot_radius`` / ``max_lin_vel`` / ``max_ang_vel`` values instead).
ROBOT_MODELS: dict[str, RobotSpec] = {'burger': BURGER, 'waffle': WAFFLE, 'waffle_pi': WAFFLE_PI}
CUSTOM_MODEL = 'custom'
AUTO_MODEL = 'auto'  # the model named by MODEL_ENV, FALLBACK_MODEL where it is unset
MODEL_ENV = 'TURTLEBOT3_MODEL'  # set on every Turtlebot3 (ROBOTIS' bringup reads it too)
FALLBACK_MODEL = 'burger'
DEFAULT_MODEL = AUTO_MODEL


def model_from_env(env) -> tuple[str, str]:
    """
    Return ``(model, where from)`` for ``robot_model: auto``: ``$TURTLEBOT3_MODEL``, else burger.

    :param env: the environment (``os.environ``).
    :raises ValueError: a ``TURTLEBOT3_MODEL`` that names no model (the message names both).
    """
    value = env.get(MODEL_ENV, '').strip()
    if not value:
        return FALLBACK_MODEL, f'{MODEL_ENV} unset'
    if value.lower() not in ROBOT_MODELS:
        raise ValueError(f'robot_model {AUTO_MODEL} takes {MODEL_ENV}, which is {value!r}, not '
                         f'one of {", ".join(ROBOT_MODELS)}; fix {MODEL_ENV} or set robot_model')
    return value.lower(), MODEL_ENV


def robot_spec(name: str) -> RobotSpec:
    """
    Return the :class:`RobotSpec` of a named model (``burger``, ``waffle`` or ``waffle_pi``).

    :raises ValueError: for any other name (``custom`` included: it has no fixed numbers),
        naming the models there are.
    """
    try:
        return ROBOT_MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(f'robot_model must be one of {", ".join(ROBOT_MODELS)} '
                         f'(or {CUSTOM_MODEL!r} with explicit limits), got {name!r}') from None


class RobotState(enum.IntEnum):
    """
    A simulated robot's state in an episode (Eq. 6 of the paper; ``sim.world`` semantics).

    The numbers are stored in the simulator's ``status`` tensors and in saved episode traces:
    do not renumber them.
    """

    ACTIVE = 0  # still driving toward its goal
    REACHED = 1  # arrived within the goal tolerance; final
    COLLIDED = 2  # touched an obstacle, a wall or another robot; final
    TIMEOUT = 3  # still ACTIVE when the episode's step budget ran out; final


class DecisionStatus(enum.IntEnum):
    """What the navigator decided for one robot in one tick (``Decision.status``)."""

    OK = 0  # navigating: the command follows the (refined) path
    # the refinement cannot keep d_safe: stop and turn toward the path (already inside d_safe:
    # the follower's escape turns away from the nearest points and drives out)
    REFINE_FAILED_STOP = 1
    NO_GOAL = 2  # idle: no goal
    AT_GOAL = 3  # within the goal tolerance: zero command
    INVALID_INPUT = 4  # a non-finite observation: zero command


DECISION_TEXT = {DecisionStatus.OK: 'navigating',
                 DecisionStatus.REFINE_FAILED_STOP: 'stopped: refinement infeasible',
                 DecisionStatus.NO_GOAL: 'idle: no goal', DecisionStatus.AT_GOAL: 'reached',
                 DecisionStatus.INVALID_INPUT: 'stopped: bad input'}
