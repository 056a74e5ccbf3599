"""``growpath bench``: the benchmark suite of issue 3, run in one process, printed as one table.

Each comparison is measured side by side in the same run and reported as a ratio; every figure is
a median over repeats. What takes microseconds is timed in Rust (``_core.bench_growth``,
``_core.bench_cost``) so that Python's call overhead stays out; the references (scipy's HiGHS
LP, a Python loop over Pinocchio) and the whole searches are timed here. No goal is asserted: the
last column says whether the measured figure meets it.

    1. growth distance (box pair, 30-vertex pair), value and value+gradient, vs the LP of the
       paper's definition (HiGHS);
    2. one evaluation of J and its gradient on the paper's example, exact vs the paper's
       finite differences vs a Python loop over Pinocchio's RNEA derivatives;
    3. the whole global search of the demo, fast vs paper, and the ``growpath demo`` process;
    4. scaling of J+gradient with k, l, the number of obstacles (near and far) and of joints;
    5. the parallel global search, 2 threads vs 1, bit-for-bit identical;
    6. peak memory of the ``growpath demo --method fast`` process;
    7. a 7-joint Panda (example-robot-data) among 10 boxes, one combination, one thread (issue 5);
    8. ``growpath batch`` (issue 15): throughput of the local pool on 1 and 2 workers and of Ray
       on a local 2-CPU instance, and each one's overhead per task against an in-process loop.
    9. the automatic global search (issue 12): candidates, optima and classes, 2 threads vs 1, best
       J_d against the centre-seed single solve (--quick: the paper's example without seeds);
    10. one constrained local solve (hard limits, 1 cm margin) on examples/panda_table.toml and the
       cells of benchmarks/cells/, against commit 92b8edd built apart (growpath.bench_base; not in
       ``--quick``).

``--quick`` (CI) uses fewer repeats, smaller scaling grids and only the first combination for the
paper-mode search, one repeat of the Panda scene, and 8 batch tasks instead of 24 without Ray.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np

from growpath import _core
from growpath.planner import build_planner, native_obstacle, robot_model
from growpath.problem import paper_example


@dataclass
class Row:
    section: str
    measure: str
    ours: str
    reference: str = ""
    ratio: str = ""
    goal: str = ""
    met: str = ""


def _verdict(ok: bool | None) -> str:
    return "-" if ok is None else ("yes" if ok else "NO")


def _us(ns: float) -> str:
    return f"{ns / 1e3:.3g} us" if ns < 1e6 else f"{ns / 1e6:.3g} ms"


def _median_time(f, repeats: int) -> float:
    """Median wall time of ``f()`` in seconds."""
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        f()
        times.append(time.perf_counter() - began)
    return statistics.median(times)


# ---------------------------------------------------------------------------------------------
# 1. Growth distance


def _box_vertices(half):
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * half


def _pose(rotation=None, translation=(0.0, 0.0, 0.0)):
    h = np.eye(4)
    if rotation is not None:
        h[:3, :3] = rotation
    h[:3, 3] = translation
    return h


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _sphere_points(n, radii, rng):
    """``n`` points on an ellipsoid: every one is a vertex of their convex hull."""
    p = rng.normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=1)[:, None] * radii


def lp_sigma(va, sa, pa, vb, sb, pb):
    """sigma* by the LP of the paper's definition (HiGHS): min sigma over the convex weights
    l, m >= 0 with sum l = sum m = sigma and p_A + sum l_i (a_i - p_A) = p_B + sum m_j (b_j - p_B)."""
    from scipy.optimize import linprog

    world = lambda v, p: v @ p[:3, :3].T + p[:3, 3]  # noqa: E731
    a, b = world(va, pa), world(vb, pb)
    ps_a, ps_b = world(sa[None], pa)[0], world(sb[None], pb)[0]
    na, nb = len(a), len(b)
    c = np.zeros(1 + na + nb)
    c[0] = 1.0
    eq = np.zeros((5, 1 + na + nb))
    eq[0:3, 1:1 + na] = (a - ps_a).T
    eq[0:3, 1 + na:] = -(b - ps_b).T
    eq[3, 0], eq[3, 1:1 + na] = -1.0, 1.0
    eq[4, 0], eq[4, 1 + na:] = -1.0, 1.0
    rhs = np.concatenate([ps_b - ps_a, [0.0, 0.0]])
    res = linprog(c, A_eq=eq, b_eq=rhs, bounds=[(0, None)] * (1 + na + nb), method="highs")
    return res.x[0]


def growth_pairs():
    """(name, body A, body B) with bodies as (vertices, seed, pose): the paper's link 3 against
    its obstacle 1 where they overlap, and two 30-vertex polytopes that overlap."""
    link = (_box_vertices([0.25, 0.05, 0.05]), np.zeros(3), _pose(_rotation([0, 1, 1], 0.4), [0.35, -0.35, 0.15]))
    cube = (_box_vertices([0.15, 0.15, 0.15]), np.array([-0.1, -0.1, 0.1]), _pose(None, [0.4722, -0.4308, 0.09835]))
    rng = np.random.default_rng(1997)
    va, vb = _sphere_points(30, [0.3, 0.2, 0.15], rng), _sphere_points(30, [0.25, 0.25, 0.1], rng)
    poly_a = (va, va.mean(axis=0), _pose(_rotation([1, 2, 3], 0.7), [0.0, 0.0, 0.0]))
    poly_b = (vb, vb.mean(axis=0), _pose(_rotation([3, -1, 2], 1.1), [0.3, 0.2, 0.1]))
    return [("box pair", link, cube), ("30-vertex pair", poly_a, poly_b)]


def bench_growth(quick: bool) -> list[Row]:
    rows = []
    repeats, inner, lp_repeats = (5, 2000, 5) if quick else (21, 20000, 51)
    for name, (va, sa, pa), (vb, sb, pb) in growth_pairs():
        args = (va.tolist(), sa.tolist(), pa.tolist(), vb.tolist(), sb.tolist(), pb.tolist())
        value_ns, sigma = _core.bench_growth(*args, what="value", repeats=repeats, inner=inner)
        gradient_ns, _ = _core.bench_growth(*args, what="gradient", repeats=repeats, inner=inner)
        lp = lp_sigma(va, sa, pa, vb, sb, pb)
        lp_ns = 1e9 * _median_time(lambda: lp_sigma(va, sa, pa, vb, sb, pb), lp_repeats)
        agree = abs(sigma - lp) <= 1e-7 * max(1.0, abs(lp))
        box = name == "box pair"
        for what, ns, limit in (("value", value_ns, 300.0), ("value+gradient", gradient_ns, 1000.0)):
            ratio = lp_ns / ns
            goal = f">= 1000x{', < ' + _us(limit) if box else ''}"
            ok = ratio >= 1000 and (ns < limit if box else True) and agree
            rows.append(Row("1 growth", f"{name}: {what} (sigma* {sigma:.6f}, LP {lp:.6f})", _us(ns), f"LP {_us(lp_ns)}", f"{ratio:.0f}x", goal, _verdict(ok)))
    return rows


# ---------------------------------------------------------------------------------------------
# 2. One evaluation of J and its gradient


def _park3r_pinocchio():
    """The park3r arm as a Pinocchio model (as tests/test_dynamics.py builds it)."""
    import pinocchio as pin

    sizes = [(0.1, 0.1, 0.5), (0.5, 0.1, 0.1), (0.5, 0.1, 0.1)]
    masses = [50.0, 30.0, 20.0]
    origins = [(0, 0, 0), (0, 0, 0.5), (0.5, 0, 0)]
    axes = [(0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (0.0, -1.0, 0.0)]
    coms = [(0, 0, 0.25), (0.25, 0, 0), (0.25, 0, 0)]
    model = pin.Model()
    parent = 0
    for i in range(3):
        a2, b2, c2 = np.square(sizes[i])
        rotational = np.diag([b2 + c2, a2 + c2, a2 + b2]) * masses[i] / 12.0
        joint = pin.JointModelRevoluteUnaligned(np.array(axes[i]))
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), np.array(origins[i], float)), f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin.Inertia(masses[i], np.array(coms[i], float), rotational), pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    return model


def paper_point(planner):
    """The initial guess (it collides, so the obstacle term is exercised) and w_o of the paper's
    rule (w_o J_o = 100 J_d there)."""
    free = np.asarray(planner.initial_guess())
    cost = planner.evaluate(free, 0.0)
    return free, 100.0 * cost["J_d"] / cost["J_o"]


def pinocchio_loop(planner, free, problem):
    """What a user would write instead, dynamics part only (no obstacles, no spline chain rule):
    a Python loop over the samples with Pinocchio's RNEA derivatives and the gradient of F_d
    with respect to the joint state. Returns a function that runs it once, or None."""
    try:
        import pinocchio as pin
    except ImportError:
        return None
    model = _park3r_pinocchio()
    data = model.createData()
    s = planner.sample(free)
    q, qd, qdd, jerk = (np.ascontiguousarray(s[k]) for k in ("q", "qd", "qdd", "jerk"))
    lim = problem.limits
    tau_c2, omega_c2, zeta_c2 = lim.torque ** 2, lim.velocity ** 2, lim.jerk ** 2
    h = problem.time / problem.samples
    weights = np.full(len(q), h)
    weights[[0, -1]] = 0.5 * h

    def run():
        j_d = 0.0
        grads = []
        for m in range(len(q)):
            dq, dqd, mass = pin.computeRNEADerivatives(model, data, q[m], qd[m], qdd[m])
            tau = data.tau
            j_d += weights[m] * (np.sum(tau ** 2 / tau_c2) + np.sum(qd[m] ** 2 / omega_c2) + np.sum(jerk[m] ** 2 / zeta_c2))
            w = 2.0 * weights[m] * tau / tau_c2
            grads.append((w @ dq, w @ dqd + 2.0 * weights[m] * qd[m] / omega_c2, w @ np.triu(mass) + w @ np.triu(mass, 1).T, 2.0 * weights[m] * jerk[m] / zeta_c2))
        return j_d, grads

    return run


#: Time of one evaluation (ns) of J, J + exact gradient and J + finite-difference gradient,
#: measured by ``bench_cost`` and used by ``bench_search`` for the bound on its ratio.
_COST_NS = {"value": float("nan"), "gradient": float("nan"), "finite_difference": float("nan")}


def bench_cost(quick: bool) -> list[Row]:
    problem = paper_example()
    planner = build_planner(problem)
    free, weight = paper_point(planner)
    # Interleaved rounds of about 5 ms per function (J, J + gradient, J + finite differences).
    repeats, inner, fd_inner = (7, 20, 1) if quick else (41, 100, 5)
    value_ns, exact_ns, fd_ns = _core.bench_cost_side_by_side(planner, free.tolist(), weight, repeats=repeats, inner=inner, finite_difference_inner=fd_inner)
    _COST_NS.update(value=value_ns, gradient=exact_ns, finite_difference=fd_ns)
    rows = [
        Row("2 cost", "J only (n=3, k=20, l=100, 2 obstacles)", _us(value_ns)),
        Row("2 cost", "J + exact gradient, one core", _us(exact_ns), "", "", "< 50 us", _verdict(exact_ns < 50e3)),
        Row("2 cost", "J + exact gradient vs paper's finite differences", _us(exact_ns), f"FD {_us(fd_ns)}", f"{fd_ns / exact_ns:.0f}x", ">= 50x", _verdict(fd_ns / exact_ns >= 50)),
        # J + gradient costs at least J: the ratio cannot pass FD / J (RESULTS.md, section 2).
        Row("2 cost", f"FD / J alone (FD re-evaluates {fd_ns / value_ns:.0f} J's worth of samples)", f"bound {fd_ns / value_ns:.0f}x", "", "", "(bounds the ratio above)", "-"),
    ]
    run = pinocchio_loop(planner, free, problem)
    if run is None:
        rows.append(Row("2 cost", "J + gradient vs Python loop over Pinocchio", _us(exact_ns), "pinocchio not installed"))
    else:
        pin_ns = 1e9 * _median_time(run, 5 if quick else 21)
        rows.append(Row("2 cost", "J + exact gradient vs Python loop over pin RNEA derivatives (dynamics only)", _us(exact_ns), f"pin {_us(pin_ns)}", f"{pin_ns / exact_ns:.0f}x", "", "-"))
    return rows


# ---------------------------------------------------------------------------------------------
# 3, 5, 6. Global search, parallel speed-up, the demo process


def _search(planner, problem, method, threads, combinations=None):
    seeds = [o.seeds.tolist() for o in problem.obstacles]
    combinations = [list(c) for c in (combinations or problem.combinations)]
    o = problem.optimizer
    return planner.global_search(seeds, combinations, method=method, relative_decrease=o.relative_decrease, obstacle_tolerance=o.obstacle_tolerance,
                                 penalty_factor=o.penalty_factor, initial_penalty_ratio=o.initial_penalty_ratio, max_bfgs_runs=o.max_bfgs_runs,
                                 max_line_searches=o.max_line_searches, threads=threads)


def _timed_search(planner, problem, method, threads, repeats, combinations=None):
    times, result = [], None
    for _ in range(repeats):
        began = time.perf_counter()
        result = _search(planner, problem, method, threads, combinations)
        times.append(time.perf_counter() - began)
    return statistics.median(times), result


def _timed_fast_searches(planner, problem, repeats):
    """Median wall times and results of the fast search on 2 threads and on 1, timed in
    interleaved rounds (the machine's speed drifts; this way a drift falls on both)."""
    times, results = {2: [], 1: []}, {}
    for _ in range(repeats):
        for threads in (2, 1):
            began = time.perf_counter()
            results[threads] = _search(planner, problem, "fast", threads)
            times[threads].append(time.perf_counter() - began)
    return {t: (statistics.median(times[t]), results[t]) for t in times}


def demo_process(repeats: int):
    """Median wall time (s) and largest peak RSS (MB) of ``growpath demo --method fast`` as a
    child process, start-up included (getrusage of that child, via wait4)."""
    times, peaks = [], []
    for _ in range(repeats):
        began = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-m", "growpath.cli", "demo", "--method", "fast"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(child.pid, 0)
        times.append(time.perf_counter() - began)
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode != 0:
            raise RuntimeError(f"growpath demo failed with status {child.returncode}")
        peaks.append(usage.ru_maxrss / 1024.0)  # kB on Linux
    return statistics.median(times), max(peaks)


def startup_processes(repeats: int) -> dict[str, tuple[float, float]]:
    """Min and median wall time (s) of ``growpath --version`` and ``growpath --help`` as child
    processes (the command's entry point, growpath.__main__), interpreter start-up included; the
    two are run in turns."""
    times: dict[str, list[float]] = {"--version": [], "--help": []}
    for _ in range(repeats):
        for flag, runs in times.items():
            began = time.perf_counter()
            subprocess.run([sys.executable, "-m", "growpath", flag], stdout=subprocess.DEVNULL, check=True)
            runs.append(time.perf_counter() - began)
    return {flag: (min(runs), statistics.median(runs)) for flag, runs in times.items()}


#: The demo process, measured first (see ``run``).
_DEMO_PROCESS = {"wall": float("nan"), "peak": float("nan")}


def evaluation_counts(paths):
    """Line searches, value-only evaluations (the line-search steps) and gradient evaluations
    (the rest: one per line search and one per BFGS run) over the paths of a search."""
    searches = values = total = 0
    for path in paths:
        for run in path["runs"]:
            searches += len(run["history"]["evaluations"])
            values += int(run["history"]["evaluations"].sum())
            total += run["evaluations"]
    return searches, values, total - values


def ratio_bound(fast_counts, paper_counts):
    """The fast/paper ratio of the search that the evaluation counts and the measured cost of one
    evaluation allow: (paper's value evaluations + FD gradients) / (fast's value evaluations + exact
    gradients), per line search."""
    c = _COST_NS
    per = lambda n: (n[1] / n[0], n[2] / n[0])  # noqa: E731
    (fv, fg), (pv, pg) = per(fast_counts), per(paper_counts)
    return (pv * c["value"] + pg * c["finite_difference"]) / (fv * c["value"] + fg * c["gradient"]), (fv, fg), (pv, pg)


def bench_search(quick: bool) -> list[Row]:
    problem = paper_example()
    planner = build_planner(problem)
    repeats = 1 if quick else 7
    rows = []
    searches = _timed_fast_searches(planner, problem, repeats)
    fast_s, (fast_paths, fast_best) = searches[2]
    paper_combinations = problem.combinations[:1] if quick else None
    paper_s, (paper_paths, _) = _timed_search(planner, problem, "paper", 2, 1, paper_combinations)
    fast_ref_s = fast_s if not quick else _timed_search(planner, problem, "fast", 2, 1, paper_combinations)[0]
    what = "1 combination (quick)" if quick else f"{len(problem.combinations)} combinations"
    labels = problem.labels[:len(paper_paths)]
    diffs = [abs(f["cost"]["J_d"] - p["cost"]["J_d"]) / p["cost"]["J_d"] for f, p in zip(fast_paths, paper_paths)]
    worst = max(zip(diffs, labels))
    rows.append(Row("3 search", f"global search fast vs paper, {what}, 2 threads", f"{fast_ref_s:.3f} s", f"paper {paper_s:.3f} s", f"{paper_s / fast_ref_s:.1f}x", ">= 100x", _verdict(paper_s / fast_ref_s >= 100)))
    fast_counts = evaluation_counts(fast_paths[:len(paper_paths)])
    paper_counts = evaluation_counts(paper_paths)
    bound, (fv, fg), (pv, pg) = ratio_bound(fast_counts, paper_counts)
    rows.append(Row("3 search", f"evaluations per line search (value-only + gradient): fast {fv:.1f} + {fg:.2f}, paper {pv:.1f} + {pg:.2f} FD; "
                    f"line searches fast {fast_counts[0]}, paper {paper_counts[0]}", f"bound {bound:.1f}x", "", "", "(bounds the ratio above)", "-"))
    rows.append(Row("3 search", "J_d* fast vs paper: " + ", ".join(f"{lab} {d:.1e}" for d, lab in zip(diffs, labels)), f"worst {worst[0]:.1e} ({worst[1]})", "", "", "<= 1e-3", _verdict(worst[0] <= 1e-3)))
    rows.append(Row("3 search", "fast global search, 4 combinations, 2 threads (wall)", f"{fast_s:.3f} s", "", "", "< 0.3 s", _verdict(fast_s < 0.3)))
    wall, peak = _DEMO_PROCESS["wall"], _DEMO_PROCESS["peak"]
    rows.append(Row("3 search", "process `growpath demo --method fast`, start-up included", f"{wall:.2f} s", "", "", "< 1.5 s", _verdict(wall < 1.5)))
    for flag, (least, median) in startup_processes(5 if quick else 15).items():
        rows.append(Row("3 search", f"process `growpath {flag}`, start-up included: min {least:.3f} s, median of {5 if quick else 15}",
                        f"{median:.3f} s", "", "", "< 0.2 s", _verdict(median < 0.2)))
    # 5. Parallel speed-up and identical results.
    one_s, (one_paths, one_best) = searches[1]
    two_s, (two_paths, two_best) = searches[2]
    identical = one_best == two_best and all(
        np.array_equal(a["free"], b["free"]) and a["cost"] == b["cost"] for a, b in zip(one_paths, two_paths))
    speedup = one_s / two_s
    rows.append(Row("5 parallel", f"fast global search 2 threads vs 1 ({one_s:.3f} s); bit-for-bit identical: {identical}", f"{two_s:.3f} s", f"1 thread {one_s:.3f} s", f"{speedup:.2f}x", ">= 1.8x, identical", _verdict(speedup >= 1.8 and identical)))
    # 6. Peak memory.
    rows.append(Row("6 memory", "peak RSS of `growpath demo --method fast`", f"{peak:.0f} MB", "", "", "< 150 MB", _verdict(peak < 150)))
    return rows


# ---------------------------------------------------------------------------------------------
# 4. Scaling


def _exponent(xs, ys) -> float:
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def _box_obstacle(name, centre, side=0.3):
    vertices = _box_vertices([side / 2] * 3)
    return (name, vertices.tolist(), _pose(None, centre).tolist(), [0.0, 0.0, 0.0])


def _planner(problem, robot=None, obstacles=None, k=None, l=None, n=None):
    """A planner of the paper's example with some parts replaced."""
    if obstacles is None:
        obstacles = [native_obstacle(o, o.seeds[0]) for o in problem.obstacles]
    n = n or 3
    lim = problem.limits
    if n == 3:
        start = (problem.start.position.tolist(), [0.0] * 3, [0.0] * 3)
        goal = (problem.goal.position.tolist(), [0.0] * 3, [0.0] * 3)
        limits = (lim.torque.tolist(), lim.velocity.tolist(), lim.jerk.tolist())
    else:
        start = ([-0.8] * n, [0.0] * n, [0.0] * n)
        goal = ([0.8] * n, [0.0] * n, [0.0] * n)
        limits = ([500.0] * n, [12.0] * n, [1000.0] * n)
    return _core.Planner(robot or robot_model(problem), obstacles, start, goal, *limits, problem.time,
                         k or problem.knot_intervals, l or problem.samples)


def serial_chain(n: int):
    """A synthetic n-joint arm: alternating z / -y revolute joints, 0.3 m box links."""
    axes, placements, masses, coms, inertias, bodies = [], [], [], [], [], []
    for i in range(n):
        axes.append([0.0, 0.0, 1.0] if i % 2 == 0 else [0.0, -1.0, 0.0])
        placements.append(_pose(None, [0.0, 0.0, 0.0] if i == 0 else [0.3, 0.0, 0.0]).tolist())
        size = np.array([0.3, 0.08, 0.08])
        m = 10.0
        a2, b2, c2 = size ** 2
        masses.append(m)
        coms.append([0.15, 0.0, 0.0])
        inertias.append((np.diag([b2 + c2, a2 + c2, a2 + b2]) * m / 12.0).tolist())
        vertices = _box_vertices(size / 2) + [0.15, 0.0, 0.0]
        bodies.append([(vertices.tolist(), [0.15, 0.0, 0.0])])
    return _core.Robot.serial_chain(f"chain{n}", [f"joint{i + 1}" for i in range(n)], ["revolute"] * n, placements, axes,
                                    [-np.inf] * n, [np.inf] * n, masses, coms, inertias, bodies, [0.0, 0.0, -9.81])


def _time_gradient(planner, repeats, inner, weight=1e3):
    free = np.asarray(planner.initial_guess()).tolist()
    return _core.bench_cost(planner, free, weight, what="gradient", repeats=repeats, inner=inner)[0]


def bench_scaling(quick: bool) -> list[Row]:
    problem = paper_example()
    repeats, inner = (3, 10) if quick else (11, 50)
    rows = []

    ks = [10, 20, 40] if quick else [10, 20, 40, 80]
    t = [_time_gradient(_planner(problem, k=k), repeats, inner) for k in ks]
    rows.append(Row("4 scaling", "J+grad vs k " + str(ks) + ": " + ", ".join(_us(x) for x in t), f"k^{_exponent(ks, t):.2f}", "", "", "(work per sample: ~k^0)", "-"))

    ls = [50, 100, 200] if quick else [50, 100, 200, 400, 800]
    t = [_time_gradient(_planner(problem, l=l), repeats, max(1, inner * 100 // l)) for l in ls]
    e = _exponent(ls, t)
    rows.append(Row("4 scaling", "J+grad vs l " + str(ls) + ": " + ", ".join(_us(x) for x in t), f"l^{e:.2f}", "", "", "linear (<= 1.1)", _verdict(e <= 1.1)))

    counts = [1, 4, 16] if quick else [1, 2, 4, 8, 16, 32, 64]
    rng = np.random.default_rng(7)
    # Near obstacles: small cubes in the arm's workspace (the broad phase cannot reject them
    # everywhere); far obstacles: 5 m and more away from the base.
    near = [_box_obstacle(f"near{i}", [rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9), rng.uniform(0.0, 1.0)], 0.1) for i in range(max(counts))]
    far = [_box_obstacle(f"far{i}", [5.0 + i, 3.0, 1.0]) for i in range(max(counts))]
    base = _time_gradient(_planner(problem, obstacles=[]), repeats, inner)
    t_near = [_time_gradient(_planner(problem, obstacles=near[:c]), repeats, inner) for c in counts]
    t_far = [_time_gradient(_planner(problem, obstacles=far[:c]), repeats, inner) for c in counts]
    e = _exponent(counts, [x - base for x in t_near]) if all(x > base for x in t_near) else float("nan")
    rows.append(Row("4 scaling", f"J+grad vs near obstacles {counts} (no obstacle {_us(base)}): " + ", ".join(_us(x) for x in t_near),
                    f"(t - t_0) ~ N^{e:.2f}" if e == e else "no fit: timing noise (some t <= t_0)", "", "", "linear (<= 1.1)",
                    _verdict(e <= 1.1 if e == e else None)))
    per_far = (t_far[-1] - base) / counts[-1]
    rows.append(Row("4 scaling", f"J+grad vs far obstacles {counts}: " + ", ".join(_us(x) for x in t_far),
                    f"+{100 * per_far / base:.2f}% per far obstacle", "", "", "almost nothing (< 1%)", _verdict(per_far / base < 0.01)))

    joints = [3, 6, 7]
    t = [_time_gradient(_planner(problem, robot=serial_chain(n), obstacles=[], n=n), repeats, inner) for n in joints]
    rows.append(Row("4 scaling", "J+grad vs joints (synthetic chains, no obstacle) " + str(joints) + ": " + ", ".join(_us(x) for x in t), f"n^{_exponent(joints, t):.2f}", "", "", "(O(n) adjoint sweep)", "-"))
    return rows


# ---------------------------------------------------------------------------------------------
# 7. A 7-joint Panda among 10 boxes (issue 5)

#: The Panda bench scene: the start and goal of examples/panda_table.toml (the arm swings over a
#: table from one side of a shelf to the other; the straight line in joint space runs through the
#: shelf), 10 boxes: the table, an open shelf of two sides, three boards and a back, and four
#: posts. One seed per box (its centre): one combination. Hard joint, velocity and torque limits
#: and a 1 cm clearance margin, as in the example; self-collision by the SRDF; collision hulls of
#: at most 24 vertices (as the example). Problem size: k = 6 knot intervals, l = 18 samples (the
#: example has k = 8, l = 48; the full run times that size too). The certificate covers the
#: motion between the samples, so coarser sampling is not less safe, but where the path cuts a
#: corner between samples it costs a re-solve with l doubled: k = 6, l = 18 needs one (l = 36),
#: and so did k = 8, l = 24 (the example's size before), which is why the example samples 48.
PANDA_SCENE_BOXES = [
    ("table", [0.45, 0.0, -0.051], [0.9, 1.4, 0.1]),  # top at z = -1 mm: the base link's polytope reaches below z = 0
    ("shelf side -y", [0.6, -0.17, 0.22], [0.26, 0.02, 0.44]),
    ("shelf side +y", [0.6, 0.17, 0.22], [0.26, 0.02, 0.44]),
    ("shelf board low", [0.6, 0.0, 0.01], [0.26, 0.32, 0.02]),
    ("shelf board mid", [0.6, 0.0, 0.2], [0.26, 0.32, 0.02]),
    ("shelf board top", [0.6, 0.0, 0.43], [0.26, 0.36, 0.02]),
    ("shelf back", [0.72, 0.0, 0.22], [0.02, 0.32, 0.44]),
    ("post far -y", [0.85, -0.65, 0.4], [0.05, 0.05, 0.8]),
    ("post far +y", [0.85, 0.65, 0.4], [0.05, 0.05, 0.8]),
    ("post near -y", [0.05, -0.65, 0.4], [0.05, 0.05, 0.8]),
]


def panda_scene(knot_intervals: int = 6, samples: int = 18) -> dict:
    """The Panda bench scene as a problem table (the TOML document as a dict)."""
    return {
        "robot": {"urdf_package": "example-robot-data", "urdf": "robots/panda_description/urdf/panda.urdf",
                  "srdf": "robots/panda_description/srdf/panda.srdf", "base": "panda_link0", "tip": "panda_link8",
                  "max_vertices": 24},
        "motion": {"time": 2.0, "start": {"position": [-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]},
                   "goal": {"position": [1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]}},
        "path": {"knot_intervals": knot_intervals, "samples": samples},
        "limits": {"jerk": [3000.0] * 7},
        "obstacles": [{"name": n, "box": {"centre": c, "size": s}} for n, c, s in PANDA_SCENE_BOXES],
        "constraints": {"joint_limits": True, "velocity_limits": True, "torque_limits": True, "clearance": 0.01},
        "optimizer": {"method": "fast", "threads": 1},
        "allowed_collisions": {"pairs": [["panda_link0", "table"]]},  # the base stands on the table
    }


def _panda_row(knot_intervals: int, samples: int, repeats: int) -> Row:
    from growpath import planner as gp
    from growpath import urdf as gu
    from growpath.problem import problem_from_dict

    walls, cpus, setups, solves, certifies = [], [], [], [], []
    for _ in range(repeats):
        gu._load_cached.cache_clear()  # the URDF import and the hulls are part of the set-up each time
        began, began_cpu = time.perf_counter(), time.process_time()
        problem = problem_from_dict(panda_scene(knot_intervals, samples), source="<bench panda>")
        combination = problem.combinations[0]
        planner = gp.build_planner(problem, combination)
        seeds = [o.seeds.tolist() for o in problem.obstacles]
        set_up = time.perf_counter()
        solutions, _ = planner.global_search(seeds, [list(combination)], threads=1, **gp._options(problem, None))
        solved = time.perf_counter()
        path = gp._finish(problem, combination, planner, solutions[0], None)
        done = time.perf_counter()
        walls.append(done - began)
        cpus.append(time.process_time() - began_cpu)
        setups.append(set_up - began)
        solves.append(solved - set_up)
        certifies.append(done - solved)
    wall, cpu, setup, solve, certify = (statistics.median(x) for x in (walls, cpus, setups, solves, certifies))
    straight = planner.evaluate(np.asarray(planner.initial_guess()), 0.0)
    cert = path.certificate or {}
    what = (f"Panda (7 joints, k={knot_intervals}, l={samples}) among 10 boxes, 1 combination, 1 thread: J_d {path.J_d:.4g}, "
            f"converged {path.converged}, feasible {path.feasible}, certified {cert.get('certified')} "
            f"(min clearance {cert.get('min_clearance', float('nan')):.3g} m), straight line J_o {straight['J_o']:.3g}; "
            f"{path.bfgs_runs} BFGS runs, {sum(path.line_searches)} line searches, l at the end {path.samples}; "
            f"set-up {setup:.3f} s + solve {solve:.3f} s + certify {certify:.3f} s (CPU {cpu:.3f} s)")
    return Row("7 panda", what, f"{wall:.3f} s", "", "", "< 2 s, converged", _verdict(wall < 2.0 and path.converged))


def bench_panda(quick: bool) -> list[Row]:
    """The Panda scene, one combination, one thread: the set-up in Python (problem, URDF import
    and hulls, native planner), the native solve (penalty loop, then augmented Lagrangian, over
    BFGS) and the certification (with its re-solves), timed apart; the goal is on their sum
    (median over repeats; the one-off imports of yourdfpy and trimesh are timed apart). The full
    run also times the example's problem size, k = 8, l = 48."""
    from growpath import urdf as gu

    try:
        gu.package_data_dir("example-robot-data")
    except ValueError as exc:
        return [Row("7 panda", "Panda among 10 boxes", "skipped", str(exc))]
    began = time.perf_counter()
    import trimesh  # noqa: F401
    import yourdfpy  # noqa: F401
    imports = time.perf_counter() - began
    rows = [_panda_row(6, 18, 1 if quick else 3)]
    if not quick:
        rows.append(_panda_row(8, 48, 3))
    rows.append(Row("7 panda", f"one-off imports of yourdfpy and trimesh (not in the figures above)", f"{imports:.3f} s"))
    return rows


def bench_local_solve(quick: bool) -> list[Row]:
    """10. One constrained local solve on real cells against commit 92b8edd, in interleaved rounds
    (growpath.bench_base; skipped in --quick and where the reference tree is not built)."""
    if quick:
        return []
    from growpath import bench_base

    return [Row(*row) for row in bench_base.rows(3)]


def _seedless_paper_problem():
    from growpath.problem import problem_from_dict

    data = paper_example().to_dict()
    for obstacle in data["obstacles"]:
        del obstacle["seeds"]
    del data["search"]
    data.pop("reference", None)
    return problem_from_dict(data, source="paper example without seeds")


#: The automatic search's time budget in the bench (s): none in effect.
UNBOUNDED_TIME_BUDGET = 1e9


def _automatic_row(name, problem) -> Row:
    """One problem's automatic search on 2 threads and on 1 against the centre-seed single solve."""
    from growpath.planner import automatic_search, solve_seed

    began = time.perf_counter()
    centre = solve_seed(problem)
    centre_s = time.perf_counter() - began
    # No time budget here: a run the budget stops is not the search's time, and which job it
    # skips depends on timing (so 2 threads and 1 could not be compared bit for bit).
    two = automatic_search(problem, threads=2, time_budget=UNBOUNDED_TIME_BUDGET)
    one = automatic_search(problem, threads=1, time_budget=UNBOUNDED_TIME_BUDGET)
    identical = [p.free.tobytes() for p in two.paths] == [p.free.tobytes() for p in one.paths]
    a = two.automatic
    best = two.best.J_d if two.best is not None else float("nan")
    ok = two.best is not None and (not centre.converged or best <= centre.J_d) and identical
    stopped = "".join(f", {threads} stopped by {r.automatic['stopped_by']}" for threads, r in (("2 threads", two), ("1 thread", one))
                      if r.automatic["stopped_by"])
    phases = ", ".join(f"{phase} {seconds:.1f}" for phase, seconds in a["phase_seconds"].items() if seconds >= 0.05)
    return Row("9 automatic", f"{name}: {a['candidates_screened']} candidates (l = {a['screen_samples']}), {a['full_solves']} full solves"
               + (f" ({a['restarts_screened']} restarts screened)" if a["restarts_screened"] else "")
               + f", {a['distinct_optima']} optima in {a['classes']} classes{stopped}; best J_d {best:.4f} vs centre seeds {centre.J_d:.4f} "
               f"({centre_s:.2f} s); 1 thread {one.wall_time:.2f} s; identical {identical}; 2 threads' phases (s): {phases}",
               f"{two.wall_time:.2f} s", f"centre {centre_s:.2f} s", f"{one.wall_time / two.wall_time:.2f}x", "best <= centre, identical", _verdict(ok))


def bench_automatic(quick: bool) -> list[Row]:
    """The automatic search (no seeds): the paper's example, and (full run) every cell of
    benchmarks/cells. The search is the screening (a penalty loop at a coarse sampling per
    candidate: 64 on the 10-box panda_bins), one full constrained solve per refined class (SQP and
    certificate, 0.2-1 s each on a Panda cell) and the restarts of the best class (with hard
    constraints only the two most promising of a round's 8, chosen by screening): on panda_bins
    the screening alone takes about half of the 15 s measured on 2026-12-17, the polish a third,
    which is why a 10-box Panda cell exceeds the 4 s guide here. The row gives the wall time of
    each phase of the 2-thread run. Both runs have no time budget
    (:data:`UNBOUNDED_TIME_BUDGET`), so that they are complete and comparable bit for bit."""
    rows = [_automatic_row("paper example without seeds", _seedless_paper_problem())]
    if not quick:
        from pathlib import Path

        from growpath.problem import load_problem

        cells = Path(__file__).resolve().parents[2] / "benchmarks" / "cells"
        for file in sorted(cells.glob("*.toml")):
            rows.append(_automatic_row(file.stem, load_problem(file)))
    return rows


# ---------------------------------------------------------------------------------------------
# 8. Batches


def batch_problem_text() -> str:
    """The paper's example made small for batches: k = 12, l = 48, combinations global and local
    (1), without its reference numbers (about 0.1 s per task on one thread)."""
    from importlib.resources import files

    text = (files("growpath") / "problems" / "park1997.toml").read_text().split("# Table 4")[0]
    for old, new in (("knot_intervals = 20", "knot_intervals = 12"), ("samples = 100", "samples = 48"),
                     ("combinations = [[0, 0], [1, 1], [0, 1], [1, 0]]", "combinations = [[0, 0], [1, 1]]"),
                     ('labels = ["global", "local (1)", "local (2)", "local (3)"]', 'labels = ["global", "local (1)"]')):
        text = text.replace(old, new)
    return text


def batch_tasks(folder: str, count: int) -> list:
    """``count`` template tasks of :func:`batch_problem_text`, the start and goal varied."""
    from growpath.batch import Task

    source = os.path.join(folder, "cell.toml")
    with open(source, "w") as fh:
        fh.write(batch_problem_text())
    text = batch_problem_text()
    return [Task(f"task-{i}", source, text, (-1.3962634015954636 + 0.01 * i, -0.7853981633974483, -0.7853981633974483),
                 (1.3962634015954636, 0.7853981633974483, 0.7853981633974483 - 0.01 * i)) for i in range(count)]


def _batch_results(out: str, tasks) -> list:
    import json

    stored = []
    for task in tasks:
        with open(os.path.join(out, "tasks", task.id, "results.json")) as fh:
            data = json.load(fh)
        data.pop("wall_time_s")
        stored.append(data)
    return stored


def _tree_cpu_s() -> float:
    """CPU time (user + system, s) of this process and of every living process below it (the
    pool's workers; a local Ray instance's servers and workers), from /proc (Linux)."""
    children: dict[int, list[int]] = {}
    ticks: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        ticks[int(entry)] = int(fields[11]) + int(fields[12])  # utime, stime
    total, stack = 0, [os.getpid()]
    while stack:
        pid = stack.pop()
        total += ticks.get(pid, 0)
        stack += children.get(pid, [])
    return total / os.sysconf("SC_CLK_TCK")


def bench_batch(quick: bool) -> list[Row]:
    """``growpath batch`` on small tasks: the in-process loop (``batch.solve_task`` one after the
    other), the local pool on 1 and on 2 workers and (full run, if Ray is installed) Ray on a
    local instance of 2 CPUs, timed in interleaved rounds with their workers already started
    (start-up timed apart), each task's files written (the summary and report, once per batch,
    timed apart). Overhead per task: (wall x workers - loop) / tasks, and in CPU time (this
    process and all below it, so that a busy machine does not count): (CPU of the run - CPU of
    the loop) / tasks."""
    import tempfile

    from growpath import batch

    count, repeats = (8, 1) if quick else (24, 3)
    rows = []
    with tempfile.TemporaryDirectory(prefix="growpath-bench-") as folder:
        tasks = batch_tasks(folder, count)
        payloads = [t.payload() for t in tasks]
        executors, startup = {}, {}
        for workers in (1, 2):
            began = time.perf_counter()
            executors[f"pool {workers}"] = pool = batch.LocalPool(workers)
            pool.start()
            batch.run_batch(tasks[:workers], os.path.join(folder, "warm-up"), pool)  # each worker imports what it needs once
            startup[f"pool {workers}"] = time.perf_counter() - began
        ray_note = None
        if quick:
            ray_note = "skipped in --quick"
        else:
            try:
                began = time.perf_counter()
                executors["ray 2"] = ray = batch.RayExecutor(None, num_cpus=2)
                batch.run_batch(tasks[:4], os.path.join(folder, "warm-up"), ray)
                startup["ray 2"] = time.perf_counter() - began
            except batch.RayUnavailable as exc:
                ray_note = f"skipped: {exc}"
        times = {name: [] for name in ["loop", *executors]}
        cpu = {name: [] for name in ["loop", *executors]}
        stored = {}
        try:
            for round_ in range(repeats):
                began, cpu_began = time.perf_counter(), _tree_cpu_s()
                for payload in payloads:
                    batch.solve_task(payload)
                times["loop"].append(time.perf_counter() - began)
                cpu["loop"].append(_tree_cpu_s() - cpu_began)
                for name, executor in executors.items():
                    out = os.path.join(folder, f"{name}-{round_}")
                    began, cpu_began = time.perf_counter(), _tree_cpu_s()
                    batch.run_batch(tasks, out, executor, summary=False)
                    times[name].append(time.perf_counter() - began)
                    cpu[name].append(_tree_cpu_s() - cpu_began)
                    stored[name] = _batch_results(out, tasks)
            began = time.perf_counter()
            rows_of_summary = batch.run_batch(tasks, out, executor, resume=True).rows  # every task done: the summary alone
            summary_s = time.perf_counter() - began
        finally:
            for executor in executors.values():
                executor.close()
    wall = {name: statistics.median(t) for name, t in times.items()}
    identical = all(s == stored["pool 1"] for s in stored.values())
    rate = {name: count / w for name, w in wall.items()}
    overhead = {name: (wall[name] * int(name.split()[1]) - wall["loop"]) / count for name in executors}
    cpu = {name: statistics.median(c) for name, c in cpu.items()}
    cpu_overhead = {name: (cpu[name] - cpu["loop"]) / count for name in executors}
    speedup = rate["pool 2"] / rate["pool 1"]
    what = f"{count} tasks (paper's example, k 12, l 48, 2 combinations)"
    rows.append(Row("8 batch", f"local pool 2 workers vs 1, {what}; identical bits: {identical}", f"{rate['pool 2']:.1f} tasks/s",
                    f"1 worker {rate['pool 1']:.1f} tasks/s", f"{speedup:.2f}x", ">= 1.8x, identical", _verdict(speedup >= 1.8 and identical)))
    cores = {name: cpu[name] / wall[name] for name in wall}
    rows.append(Row("8 batch", "CPU cores the runs obtained (CPU time / wall; a busy machine gives a session less than 2): "
                    + ", ".join(f"{name} {c:.2f}" for name, c in cores.items()), f"bound {cores['pool 2'] / cores['pool 1']:.2f}x",
                    "", "", "(bounds the pool's ratio above)", "-"))
    rows.append(Row("8 batch", f"overhead per task vs the in-process loop ({rate['loop']:.1f} tasks/s, CPU {1000 * cpu['loop'] / count:.0f} ms per task): "
                    "local pool 1 worker, 2 workers: wall; CPU",
                    f"{1000 * overhead['pool 1']:.1f}, {1000 * overhead['pool 2']:.1f} ms; {1000 * cpu_overhead['pool 1']:.1f}, {1000 * cpu_overhead['pool 2']:.1f} ms",
                    "", "", "", "-"))
    rows.append(Row("8 batch", "start-up of the local pool (spawn, import, a first task each): 1 worker, 2 workers",
                    f"{startup['pool 1']:.2f} s, {startup['pool 2']:.2f} s", "", "", "(not in the figures above)", "-"))
    rows.append(Row("8 batch", f"summary.json, summary.csv and report.html (histograms) of {len(rows_of_summary)} tasks, once per batch",
                    f"{summary_s:.2f} s", "", "", "(not in the figures above)", "-"))
    if ray_note is not None:
        rows.append(Row("8 batch", "Ray on 2 CPUs", ray_note))
    else:
        rows.append(Row("8 batch", f"Ray, local instance of 2 CPUs, {what}; identical bits: {identical}", f"{rate['ray 2']:.1f} tasks/s",
                        f"pool 2 workers {rate['pool 2']:.1f} tasks/s", f"{rate['ray 2'] / rate['pool 2']:.2f}x", "identical", _verdict(identical)))
        rows.append(Row("8 batch", f"Ray overhead per task vs the in-process loop, wall; CPU of the driver, Ray's servers and workers "
                        f"(start-up {startup['ray 2']:.1f} s not included)",
                        f"{1000 * overhead['ray 2']:.1f} ms; {1000 * cpu_overhead['ray 2']:.1f} ms", "", "", "< 50 ms",
                        _verdict(overhead["ray 2"] < 0.05)))
    return rows


# ---------------------------------------------------------------------------------------------


def format_table(rows: list[Row]) -> str:
    header = Row("section", "measure", "ours", "reference", "ratio", "goal", "met")
    cols = [[getattr(r, f) for r in [header, *rows]] for f in ("section", "measure", "ours", "reference", "ratio", "goal", "met")]
    widths = [max(len(x) for x in col) for col in cols]
    lines = []
    for i in range(len(rows) + 1):
        lines.append(" | ".join(col[i].ljust(w) for col, w in zip(cols, widths)).rstrip())
        if i == 0:
            lines.append("-+-".join("-" * w for w in widths))
    return "\n".join(lines)


def run(quick: bool = False, stream=sys.stdout) -> list[Row]:
    """Runs every benchmark and prints the table to ``stream``; returns the rows."""
    began = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    # The child's peak RSS counts the memory it had at fork, i.e. ours: measure it before scipy,
    # Pinocchio and the benchmarks' data are loaded.
    _DEMO_PROCESS["wall"], _DEMO_PROCESS["peak"] = demo_process(1 if quick else 3)
    rows = []
    for part in (bench_growth, bench_cost, bench_search, bench_scaling, bench_panda, bench_batch, bench_automatic, bench_local_solve):
        rows += part(quick)
    rows.sort(key=lambda r: r.section)
    print(format_table(rows), file=stream)
    print(f"growpath bench{' --quick' if quick else ''}: {os.cpu_count()} CPUs, load average {load:.2f} at the start, "
          f"{time.perf_counter() - began:.1f} s; medians over repeats", file=stream)
    return rows
