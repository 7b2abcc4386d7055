"""The Drake reference engine (benchmarks/engines/drake_engine.py): Drake's ``MultibodyPlant<double>`` agrees
with Pinocchio on the catalogue and on random chains; its g has eombench's sign (Drake's own forward dynamics
says so); a constrained robot gets the tree's terms and a one-line refusal of (10.40); and it takes
``chain:1000`` — built in a second, in memory far from n³, without recursion in Python — where Pinocchio
and PyBullet cannot.

The engines are compared as in ``eombench references``; the tests here add what is Drake's own.
"""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import time

import numpy as np
import pytest
from constrained_robots import coupled_chain
from handmade_robots import branching_tree, random_chain
from test_deep_models import _last_links, fresh_process_number, recursion_headroom

from eombench.benchmarks.engines import ENGINES, get_engine
from eombench.benchmarks.engines.base import ConstraintsUnsupported
from eombench.benchmarks.engines.drake_engine import DrakeEngine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.references import cross_check
from eombench.benchmarks.harness.states import random_states
from eombench.robots.catalogue import get_robot
from eombench.robots.model import ModelError

TOL = 1e-12
"""Drake against Pinocchio on robots of at most 50 joints: rounding grows like n ε (1.1e-14 at n = 50;
measured 8e-15 on chain:50), a model difference shows at 1e-6 or above."""

ROBOTS = {
    "puma560": lambda: get_robot("puma560"),
    "ur5": lambda: get_robot("ur5"),                      # root link "world": Drake's world body, not welded
    "iiwa": lambda: get_robot("iiwa"),
    "scara": lambda: get_robot("scara"),                  # prismatic joints
    "branching_tree": branching_tree,                     # Drake numbers the tree in its own order
    **{f"chain:{n}:{seed}": (lambda n=n, seed=seed: get_robot(f"chain:{n}:{seed}")) for n, seed in
       ((3, 1), (12, 2), (50, 3))},
    "random_chain_9": lambda: random_chain(9, seed=4),
}


def test_drake_is_registered_with_its_version():
    assert ENGINES["drake"] is DrakeEngine and get_engine("drake") is DrakeEngine
    assert DrakeEngine.version() == importlib.metadata.version("drake")
    assert DrakeEngine.limit_exceeded(get_robot("chain:1000")) is None


@pytest.mark.parametrize("name", list(ROBOTS))
def test_drake_agrees_with_pinocchio(name):
    robot = ROBOTS[name]()
    with get_engine("drake")(robot) as drake, get_engine("pinocchio")(robot) as pinocchio:
        for k, (q, qd, _) in enumerate(random_states(robot, 4, seed=9)):
            ours, theirs = drake.evaluate(q, qd), pinocchio.evaluate(q, qd)
            for term in ("M", "h", "g"):
                difference = relative_difference(getattr(ours, term), getattr(theirs, term))
                assert difference <= TOL, f"{name}: {term} at state {k}: {difference:.2e}"
            assert np.abs(ours.h).max() > 0 and np.abs(ours.g).max() > 0       # not two zeros agreeing
            assert ours.C is None


@pytest.mark.parametrize("name", ["iiwa", "branching_tree", "chain:12:2"])
def test_drakes_own_forward_dynamics_solves_eombenchs_form(name):
    """``M q̈ + h + g = τ`` with the engine's terms, where ``q̈`` is what Drake's forward dynamics (its
    articulated-body algorithm, apart from CalcMassMatrix and CalcBiasTerm) gives under the generalized
    force ``τ``: a gravity term of Drake's sign (``τ_g``, on the right) would leave ``2 g`` over."""
    robot = ROBOTS[name]()
    with get_engine("drake")(robot) as engine:
        plant, context, index = engine.plant, engine.context, engine._engine_index
        for q, qd, _ in random_states(robot, 3, seed=2):
            tau = np.random.default_rng(5).uniform(-20, 20, robot.dof)
            result = engine.evaluate(q, qd)
            drake_q, drake_v, drake_tau = (np.empty(robot.dof) for _ in range(3))
            drake_q[index], drake_v[index], drake_tau[index] = q, qd, tau
            plant.SetPositions(context, drake_q)
            plant.SetVelocities(context, drake_v)
            plant.get_applied_generalized_force_input_port().FixValue(context, drake_tau)
            qdd = plant.EvalTimeDerivatives(context).get_generalized_velocity().CopyToVector()[index]
            residual = result.M @ qdd + result.h + result.g - tau
            assert np.abs(residual).max() <= 1e-10 * (np.abs(tau).max() + np.abs(result.g).max())
            assert np.abs(result.g).max() > 1.0


# ---------------------------------------------------------------------------
# What Drake cannot take
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("make", [lambda: get_robot("fourbar"), lambda: get_robot("panda_fingers"),
                                  coupled_chain], ids=["fourbar", "panda_fingers", "coupled_chain"])
def test_a_constrained_robot_gets_its_trees_terms_and_a_one_line_refusal_of_10_40(make):
    """The URDF carries the spanning tree: Drake's M, h, g are the tree's (Pinocchio's), and a continuous
    MultibodyPlant has no constraints, so (10.40) is refused in one line."""
    robot = make()
    numeric = robot.numeric() if robot.is_parametric else robot
    q, qd, tau = (np.asarray(numeric.assembly, dtype=float) if numeric.assembly else np.zeros(numeric.dof),
                  np.zeros(numeric.dof), np.zeros(numeric.dof))
    with get_engine("drake")(robot) as drake, get_engine("pinocchio")(robot) as pinocchio:
        assert relative_difference(drake.mass_matrix(q), pinocchio.mass_matrix(q)) <= TOL
        with pytest.raises(ConstraintsUnsupported) as refused:
            drake.constrained_dynamics(q, qd, tau)
    message = str(refused.value)
    assert "\n" not in message and message.startswith("drake does not solve constrained dynamics here")
    assert "continuous MultibodyPlant" in message


def test_references_on_a_closed_chain_say_drake_has_no_constrained_dynamics():
    report = cross_check(get_robot("fourbar"), states=2)
    assert [engine["name"] for engine in report["engines"]] == ["pinocchio", "mujoco", "pybullet", "drake"]
    assert report["ok"] is True
    constrained = report["constrained"]
    assert set(constrained["unsupported"]) == {"pybullet", "drake"}
    assert constrained["unsupported"]["drake"].startswith("drake does not solve constrained dynamics here")
    assert set(constrained["states"][0]["engines"]) == {"pinocchio", "mujoco"}


def test_a_urdf_drake_refuses_is_a_model_error_in_one_line(monkeypatch):
    import eombench.benchmarks.engines.drake_engine as drake_engine

    original = drake_engine.drake_urdf
    monkeypatch.setattr(drake_engine, "drake_urdf", lambda robot: original(robot).replace("<robot ", "<robot><r "))
    with pytest.raises(ModelError) as refused:
        DrakeEngine(get_robot("chain:3"))
    message = str(refused.value)
    assert message.startswith("chain:3:0: Drake could not read the exported URDF: ") and "\n" not in message


def test_the_root_links_inertial_is_what_drake_would_warn_about():
    """Handed the exported URDF as it is, Drake's strict parser refuses the UR5's (its root link is ``world``,
    which takes no mass properties in Drake); the engine hands it over without the root's inertial."""
    from eombench.benchmarks.engines.drake_plant import plant_from_urdf, root_link, urdf_for_drake
    from eombench.robots.export import to_urdf

    robot = get_robot("ur5")
    urdf, root = to_urdf(robot), root_link(robot)
    assert root == "world"
    with pytest.raises(RuntimeError, match="world.*<inertial> tag is being ignored"):
        plant_from_urdf(urdf, root, robot.gravity, strict=True)
    plant = plant_from_urdf(urdf_for_drake(urdf, root), root, robot.gravity, strict=True)
    assert plant.num_positions() == robot.dof == 6


def test_a_joint_drake_does_not_give_one_position_and_one_velocity_is_refused():
    from eombench.benchmarks.engines.drake_plant import coordinate_indices, plant_from_urdf

    robot = get_robot("chain:1")
    urdf = ('<robot name="r"><link name="base"/><link name="link1"><inertial><mass value="1"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
            f'<joint name="{robot.joints[0].name}" type="planar"><parent link="base"/><child link="link1"/>'
            '<axis xyz="0 0 1"/></joint></robot>')
    with pytest.raises(ModelError,
                       match=r"chain:1:0: Drake's plant has 3 positions and 3 velocities for 1 coordinates"):
        coordinate_indices(robot, plant_from_urdf(urdf, "base", robot.gravity))


# ---------------------------------------------------------------------------
# chain:1000
# ---------------------------------------------------------------------------

def test_drake_takes_a_chain_of_1000_joints_without_recursion_and_its_mass_matrix_is_right():
    """Built and evaluated under the recursion headroom (after a small chain, for the imports); the block of
    the last 40 joints of M depends on them alone, so Pinocchio on that 40-joint subchain checks it (as for
    MuJoCo in test_deep_models).  Measured here: the engine built in 0.5 to 1 s, M, h, g in 25 to 50 ms."""
    robot, tail = get_robot("chain:1000"), 40
    with get_engine("drake")(get_robot("chain:5")):
        pass
    start = time.perf_counter()
    with recursion_headroom(), get_engine("drake")(robot) as engine:
        built = time.perf_counter() - start
        states = random_states(robot, 2, seed=1)
        start = time.perf_counter()
        results = [engine.evaluate(q, qd) for q, qd, _ in states]
        evaluated = (time.perf_counter() - start) / len(states)
    assert engine.plant.num_positions() == 1000
    with get_engine("pinocchio")(_last_links(robot, tail)) as reference:
        for (q, _, _), result in zip(states, results):
            assert relative_difference(result.M[-tail:, -tail:], reference.mass_matrix(q[-tail:])) < 1e-12
            assert np.array_equal(result.M, result.M.T)
            np.linalg.cholesky(result.M)                   # positive definite (eigvalsh would take seconds)
    assert built < 10 and evaluated < 2, f"plant {built:.2f} s, M, h, g {evaluated:.3f} s"


def test_drake_on_chain_1000_needs_far_less_than_n_cubed_memory():
    """The peak memory of building the engine for chain:1000 and evaluating it once, in a fresh process
    (``VmHWM``, as for Pinocchio's Data in test_deep_models): measured 0.15 GB, nothing like the 8 GB of one
    n × n × n tensor of doubles.  Limit: 1 GB."""
    script = (
        "import numpy as np\n"
        "import pydrake.multibody.plant, pydrake.multibody.parsing\n"
        "from eombench.benchmarks.engines import get_engine\n"
        "from eombench.robots.catalogue import get_robot\n"
        "def peak():\n"
        "    return next(int(l.split()[1]) * 1024 for l in open('/proc/self/status') if l.startswith('VmHWM'))\n"
        "robot = get_robot('chain:1000')\n"
        "before = peak()\n"
        "engine = get_engine('drake')(robot)\n"
        "q = np.linspace(-1, 1, 1000)\n"
        "engine.evaluate(q, q)\n"
        "print(peak() - before)\n")
    grown = fresh_process_number(script)
    assert 8 * 1000 ** 2 < grown < 1_000_000_000


def test_the_engines_package_imports_pydrake_only_when_a_drake_engine_is_built():
    """The benchmark cells import the engines but do not compare with Drake: they do not pay its import."""
    script = (
        "import sys\n"
        "from eombench.benchmarks.engines import get_engine\n"
        "from eombench.robots.catalogue import get_robot\n"
        "print('pydrake' in sys.modules)\n"
        "get_engine('drake')(get_robot('chain:2'))\n"
        "print('pydrake.multibody.plant' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.split() == ["False", "True"]
