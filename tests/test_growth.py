"""Growth function (PAPER.md, section 2) against the paper's LP definition (HiGHS) and Coal."""

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from growpath import _core

coal = pytest.importorskip("coal")


def random_pose(rng, spread):
    t = np.eye(4)
    t[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    t[:3, 3] = rng.uniform(-spread, spread, 3)
    return t


def random_seed(rng, vertices):
    w = rng.uniform(0.05, 1.0, len(vertices))
    mix = w @ vertices / w.sum()
    c = vertices.mean(axis=0)
    return c + rng.uniform(0.0, 0.9) * (mix - c)


def random_box(rng):
    he = rng.uniform(0.05, 0.6, 3)
    local = random_pose(rng, 0.3)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * he
    vertices = corners @ local[:3, :3].T + local[:3, 3]
    seed = local[:3, :3] @ (he * rng.uniform(-0.9, 0.9, 3)) + local[:3, 3]
    return vertices, seed, he, local


def random_polytope(rng):
    """Hull vertices of random Gaussian points (ellipsoidal spread), seed inside."""
    n = rng.integers(6, 40)
    pts = rng.normal(size=(n, 3)) * rng.uniform(0.1, 0.5, 3) + rng.uniform(-0.2, 0.2, 3)
    vertices = pts[ConvexHull(pts).vertices]
    return vertices, random_seed(rng, vertices)


def world(vertices, pose):
    return vertices @ pose[:3, :3].T + pose[:3, 3]


def lp_sigma(va, sa, pa, vb, sb, pb):
    """min sigma s.t. p_A + sum l_i (a_i - p_A) = p_B + sum m_j (b_j - p_B), l, m >= 0,
    sum l = sum m = sigma (points of A(sigma) and B(sigma) as sigma times convex combinations)."""
    a, b = world(va, pa), world(vb, pb)
    ps_a, ps_b = world(sa[None], pa)[0], world(sb[None], pb)[0]
    na, nb = len(a), len(b)
    c = np.zeros(1 + na + nb)
    c[0] = 1.0
    eq = np.zeros((5, 1 + na + nb))
    eq[0:3, 1 : 1 + na] = (a - ps_a).T
    eq[0:3, 1 + na :] = -(b - ps_b).T
    eq[3, 0], eq[3, 1 : 1 + na] = -1.0, 1.0
    eq[4, 0], eq[4, 1 + na :] = -1.0, 1.0
    rhs = np.concatenate([ps_b - ps_a, [0.0, 0.0]])
    res = linprog(
        c,
        A_eq=eq,
        b_eq=rhs,
        bounds=[(0, None)] * (1 + na + nb),
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    assert res.status == 0, res.message
    return res.x[0]


def box_pairs(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        va, sa, hea, la = random_box(rng)
        vb, sb, heb, lb = random_box(rng)
        spread = 0.4 if i % 2 == 0 else 1.5
        out.append(((va, sa, random_pose(rng, spread)), (vb, sb, random_pose(rng, spread)), (hea, la, heb, lb)))
    return out


def polytope_pairs(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        va, sa = random_polytope(rng)
        vb, sb = random_polytope(rng)
        spread = 0.3 if i % 2 == 0 else 1.2
        out.append(((va, sa, random_pose(rng, spread)), (vb, sb, random_pose(rng, spread)), None))
    return out


@pytest.mark.parametrize("make", [box_pairs, polytope_pairs], ids=["boxes", "polytopes"])
def test_against_highs_lp(make):
    pairs = make(300, 1)
    errs, below = [], 0
    for (va, sa, pa), (vb, sb, pb), _ in pairs:
        s = _core.growth_function(va, sa, pa, vb, sb, pb)
        ref = lp_sigma(va, sa, pa, vb, sb, pb)
        errs.append(abs(s - ref) / max(1.0, abs(ref)))
        below += s < 1.0
    print(f"{make.__name__}: max |sigma - LP| / max(1, sigma) = {max(errs):.2e}, {below} of {len(pairs)} overlapping")
    assert max(errs) < 1e-9
    assert 0.2 * len(pairs) < below < 0.8 * len(pairs), "want both overlapping and separated pairs"


def coal_transform(pose):
    return coal.Transform3s(pose[:3, :3].copy(), pose[:3, 3].copy())


def coal_convex(vertices):
    pts = coal.StdVec_Vec3s()
    for v in vertices:
        pts.append(np.asarray(v, dtype=float))
    return coal.Convex.convexHull(pts, False, None)


def coal_pair(a, b, boxes):
    """A pair of box_pairs / polytope_pairs as Coal geometries and transforms (g1, t1, g2, t2):
    boxes as coal.Box (``boxes`` = half extents and local poses), polytopes as hulls."""
    (va, pa), (vb, pb) = a, b
    if boxes is not None:
        hea, la, heb, lb = boxes
        return coal.Box(2 * hea), coal_transform(pa @ la), coal.Box(2 * heb), coal_transform(pb @ lb)
    return coal_convex(va), coal_transform(pa), coal_convex(vb), coal_transform(pb)


def coal_distance(g1, t1, g2, t2):
    res = coal.DistanceResult()
    coal.distance(g1, t1, g2, t2, coal.DistanceRequest(), res)
    cres = coal.CollisionResult()
    coal.collide(g1, t1, g2, t2, coal.CollisionRequest(), cres)
    return res.min_distance, cres.isCollision()


@pytest.mark.parametrize("kind", ["boxes", "polytopes"])
def test_against_coal(kind):
    pairs = box_pairs(300, 2) if kind == "boxes" else polytope_pairs(300, 2)
    agree, touching, apart = 0, 0, 0
    for (va, sa, pa), (vb, sb, pb), boxes in pairs:
        dist, collision = coal_distance(*coal_pair((va, pa), (vb, pb), boxes))
        s = _core.growth_function(va, sa, pa, vb, sb, pb)
        # Skip grazing pairs: separated by less than 1e-6, or overlapping with sigma* within
        # 1e-7 of 1 (Coal's unsigned distance does not measure penetration).
        if (not collision and dist < 1e-6) or (collision and abs(s - 1.0) < 1e-7):
            touching += 1
            continue
        separated = not collision
        apart += separated
        assert (s > 1.0) == separated, (s, dist, collision)
        agree += 1
    print(f"{kind}: Coal agrees on {agree} pairs ({apart} apart), {touching} near-touching skipped")
    assert agree >= 280 and 50 < apart < agree - 50


@pytest.mark.parametrize("kind", ["boxes", "polytopes"])
def test_distance_bounds_against_coal(kind):
    """GJK's certified bounds (used by the certificate of clearance) bracket Coal's distance and
    meet it to 1e-9 on separated pairs; overlapping pairs get no positive lower bound."""
    pairs = box_pairs(300, 6) if kind == "boxes" else polytope_pairs(300, 6)
    errors, apart = [], 0
    for (va, sa, pa), (vb, sb, pb), boxes in pairs:
        dist, collision = coal_distance(*coal_pair((va, pa), (vb, pb), boxes))
        lower, upper = _core.distance((va, sa), pa, (vb, sb), pb)
        if collision:
            assert lower <= 1e-12, (lower, dist)
            continue
        apart += 1
        assert lower <= dist + 1e-9 and upper >= dist - 1e-9, (lower, upper, dist)
        errors.append(abs(lower - dist))
    print(f"{kind}: {apart} separated pairs, max |lower - Coal| = {max(errors):.1e} m")
    assert apart > 50 and max(errors) < 1e-9


def test_symmetry_and_invariance():
    rng = np.random.default_rng(3)
    for (va, sa, pa), (vb, sb, pb), _ in box_pairs(100, 4) + polytope_pairs(100, 5):
        s = _core.growth_function(va, sa, pa, vb, sb, pb)
        assert abs(s - _core.growth_function(vb, sb, pb, va, sa, pa)) <= 1e-12 * max(1.0, s)
        m = random_pose(rng, 3.0)
        assert abs(s - _core.growth_function(va, sa, m @ pa, vb, sb, m @ pb)) <= 1e-12 * max(1.0, s)
        # Moving the vertices into the world frame and using identity poses changes nothing.
        eye = np.eye(4)
        sw = _core.growth_function(world(va, pa), world(sa[None], pa)[0], eye, world(vb, pb), world(sb[None], pb)[0], eye)
        assert abs(s - sw) <= 1e-11 * max(1.0, s)


def test_gradient_and_penetration():
    rng = np.random.default_rng(6)
    h = 1e-6
    worst = 0.0
    for (va, sa, pa), (vb, sb, pb), _ in box_pairs(40, 7):
        s, ga, gb = _core.growth_function_with_gradient(va, sa, pa, vb, sb, pb)
        assert s == pytest.approx(_core.growth_function(va, sa, pa, vb, sb, pb), rel=1e-13)
        for k in range(6):
            tw = np.zeros(6)
            tw[k] = h
            def moved(pose, t):
                m = np.eye(4)
                m[:3, :3] = Rotation.from_rotvec(t[:3]).as_matrix()
                m[:3, 3] = t[3:]
                return m @ pose
            fa = (_core.growth_function(va, sa, moved(pa, tw), vb, sb, pb) - _core.growth_function(va, sa, moved(pa, -tw), vb, sb, pb)) / (2 * h)
            fb = (_core.growth_function(va, sa, pa, vb, sb, moved(pb, tw)) - _core.growth_function(va, sa, pa, vb, sb, moved(pb, -tw))) / (2 * h)
            scale = max(1.0, np.abs(ga).max(), np.abs(gb).max())
            worst = max(worst, abs(fa - ga[k]) / scale, abs(fb - gb[k]) / scale)
        dp = _core.penetration_growth_distance(va, sa, pa, vb, sb, pb)
        d = 0.5 * max(np.linalg.norm(x - y) for x in va for y in va) + 0.5 * max(np.linalg.norm(x - y) for x in vb for y in vb)
        assert dp == pytest.approx(d * max(0.0, 1.0 - s), rel=1e-12, abs=1e-15)
    print(f"gradient vs central differences: max error {worst:.2e}")
    assert worst < 1e-6


def test_bad_input_raises_value_error():
    cube = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    eye = np.eye(4)
    with pytest.raises(ValueError, match="coplanar"):
        _core.growth_function(cube[:4] * [1, 1, 0], [0, 0, 0], eye, cube, [0, 0, 0], eye)
    with pytest.raises(ValueError, match="vertex 8"):
        _core.growth_function(np.vstack([cube, [[0.1, 0.1, 0.1]]]), [0, 0, 0], eye, cube, [0, 0, 0], eye)
    with pytest.raises(ValueError, match="seed"):
        _core.growth_function(cube, [0, 0, 0], eye, cube, [0.7, 0, 0], eye)
    with pytest.raises(ValueError, match="at least 4"):
        _core.growth_function(cube[:3], [0, 0, 0], eye, cube, [0, 0, 0], eye)
    with pytest.raises(ValueError, match="rotation"):
        _core.growth_function(cube, [0, 0, 0], 2 * eye, cube, [0, 0, 0], eye)
    info = _core.convex_body_info(cube, [0.1, 0.0, 0.0])
    assert len(info["face_normals"]) == 6 and len(info["edge_directions"]) == 3
    assert info["half_diameter"] == pytest.approx(np.sqrt(3) / 2)


def test_growth_functions_batch_equals_the_single_calls():
    """_core.growth_functions (every body at m placements against every obstacle, the viewer's
    sigma*) gives the same bits as growth_function pair by pair; bad shapes are one ValueError."""
    rng = np.random.default_rng(7)
    bodies = [dict(type="polytope", vertices=v.tolist(), seed=s.tolist()) for v, s in (random_polytope(rng) for _ in range(3))]
    bodies.append(dict(type="sphere", centre=[0.1, 0.0, 0.0], radius=0.2, seed=[0.1, 0.0, 0.0]))
    obstacles = [dict(type="polytope", vertices=v.tolist(), seed=s.tolist()) for v, s, _, _ in (random_box(rng) for _ in range(2))]
    obstacles.append(dict(type="capsule", a=[0.0, 0.0, -0.2], b=[0.0, 0.0, 0.2], radius=0.1))
    poses = np.array([[random_pose(rng, 0.8) for _ in bodies] for _ in range(5)])
    obstacle_poses = np.array([random_pose(rng, 0.8) for _ in obstacles])
    sigma = _core.growth_functions(bodies, poses, obstacles, obstacle_poses)
    assert sigma.shape == (5, len(bodies), len(obstacles))
    for m in range(5):
        for i, body in enumerate(bodies):
            for j, obstacle in enumerate(obstacles):
                assert sigma[m, i, j] == _core.growth_function(body, poses[m, i], obstacle, obstacle_poses[j])
    with pytest.raises(ValueError, match=r"poses_a must be \(m, 4, 4, 4\)"):
        _core.growth_functions(bodies, poses[:, :3], obstacles, obstacle_poses)
    with pytest.raises(ValueError, match=r"poses_a\[0, 1\]: the rotation"):
        bad = poses.copy()
        bad[0, 1, :3, :3] *= 2.0
        _core.growth_functions(bodies, bad, obstacles, obstacle_poses)


# --------------------------------------------------------------------------------------------
# Spheres and capsules (body-spec dicts) against Coal: sigma* by bisection on the definition,
# Coal's distance deciding whether the grown bodies A(sigma), B(sigma) are apart.


def random_round(rng, kind):
    """A random sphere or capsule spec (local frame) with a seed strictly inside."""
    r = rng.uniform(0.05, 0.5)
    c = rng.uniform(-0.3, 0.3, 3)
    u = rng.normal(size=3)
    u *= rng.uniform(0.0, 0.95) * r / np.linalg.norm(u)
    if kind == "sphere":
        return {"type": "sphere", "centre": c.tolist(), "radius": r, "seed": (c + u).tolist()}
    axis = rng.normal(size=3)
    axis *= rng.uniform(0.05, 0.6) / np.linalg.norm(axis)
    a, b = c - axis, c + axis
    t = rng.uniform(0.0, 1.0)
    return {"type": "capsule", "a": a.tolist(), "b": b.tolist(), "radius": r, "seed": (a + t * (b - a) + u).tolist()}


def random_cylinder(rng):
    """A random cylinder spec (local frame) with a seed strictly inside."""
    c, axis = rng.uniform(-0.3, 0.3, 3), rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    h, r = rng.uniform(0.05, 0.5), rng.uniform(0.05, 0.4)
    y = rng.normal(size=3)
    y -= axis * (axis @ y)
    y *= rng.uniform(0.0, 0.9) * r / np.linalg.norm(y)
    seed = c + axis * h * rng.uniform(-0.9, 0.9) + y
    return {"type": "cylinder", "centre": c.tolist(), "axis": axis.tolist(), "half_length": h, "radius": r, "seed": seed.tolist()}


def random_spec(rng, kind):
    if kind == "cylinder":
        return random_cylinder(rng), None
    if kind in ("sphere", "capsule"):
        return random_round(rng, kind), None
    if kind == "box":
        vertices, seed, he, local = random_box(rng)
        return {"type": "polytope", "vertices": vertices.tolist(), "seed": seed.tolist()}, (he, local)
    vertices, seed = random_polytope(rng)
    return {"type": "polytope", "vertices": vertices.tolist(), "seed": seed.tolist()}, None


def z_to(direction):
    """A rotation taking the z axis to the unit vector ``direction``."""
    rot, _ = Rotation.align_vectors([direction], [[0.0, 0.0, 1.0]])
    return rot.as_matrix()


def coal_grown(spec, box, pose, sigma):
    """Coal geometry and transform of the body grown by sigma about its seed, placed by pose."""
    R, t = pose[:3, :3], pose[:3, 3]
    seed = R @ np.asarray(spec["seed"]) + t
    grow = lambda x: seed + sigma * (R @ np.asarray(x) + t - seed)  # noqa: E731
    if spec["type"] == "sphere":
        return coal.Sphere(sigma * spec["radius"]), coal.Transform3s(np.eye(3), grow(spec["centre"]))
    if spec["type"] == "capsule":
        a, b = grow(spec["a"]), grow(spec["b"])
        axis = b - a
        length = np.linalg.norm(axis)
        return coal.Capsule(sigma * spec["radius"], length), coal.Transform3s(z_to(axis / length), (a + b) / 2)
    if spec["type"] == "cylinder":
        axis = R @ np.asarray(spec["axis"])
        return (coal.Cylinder(sigma * spec["radius"], 2 * sigma * spec["half_length"]),
                coal.Transform3s(z_to(axis / np.linalg.norm(axis)), grow(spec["centre"])))
    if box is not None:
        he, local = box
        frame = pose @ local
        return coal.Box(2 * sigma * he), coal.Transform3s(frame[:3, :3].copy(), grow(local[:3, 3]))
    return coal_convex([grow(v) for v in spec["vertices"]]), coal.Transform3s()


def coal_apart(g1, t1, g2, t2):
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-15
    request.gjk_max_iterations = 1000
    return coal.distance(g1, t1, g2, t2, request, coal.DistanceResult()) > 0.0


def coal_sigma(a, box_a, pa, b, box_b, pb, rel=1e-13):
    """sigma* by bisection: the largest sigma with A(sigma), B(sigma) apart (Coal's distance)."""
    apart = lambda s: coal_apart(*coal_grown(a, box_a, pa, s), *coal_grown(b, box_b, pb, s))  # noqa: E731
    lo, hi = 0.0, 1.0
    while apart(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > rel * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if apart(mid) else (lo, mid)
    return 0.5 * (lo + hi)


ROUND_PAIRS = [("sphere", "sphere"), ("sphere", "capsule"), ("capsule", "capsule"), ("sphere", "box"),
               ("capsule", "box"), ("sphere", "polytope"), ("capsule", "polytope")]


def round_pairs(kinds, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        (a, box_a), (b, box_b) = random_spec(rng, kinds[0]), random_spec(rng, kinds[1])
        spread = 0.4 if i % 2 == 0 else 1.2
        out.append((a, box_a, random_pose(rng, spread), b, box_b, random_pose(rng, spread)))
    return out


@pytest.mark.parametrize("kinds", ROUND_PAIRS, ids=["-".join(k) for k in ROUND_PAIRS])
def test_spheres_and_capsules_against_coal_bisection(kinds):
    """sigma* of the binding agrees with the bisection on Coal's distance to 1e-9 relative."""
    pairs = round_pairs(kinds, 12 if "polytope" in kinds else 25, 11)
    worst = 0.0
    for a, box_a, pa, b, box_b, pb in pairs:
        s = _core.growth_function(a, pa, b, pb)
        ref = coal_sigma(a, box_a, pa, b, box_b, pb)
        worst = max(worst, abs(s - ref) / ref)
    print(f"{kinds}: max |sigma - Coal bisection| / sigma = {worst:.2e}")
    assert worst < 1e-9


CYLINDER_PAIRS = [("cylinder", k) for k in ("cylinder", "sphere", "capsule", "box", "polytope")]


#: How closely the bisection on Coal's distance pins sigma* down for cylinder pairs. Against a
#: sphere or capsule Coal's GJK converges to rounding; against flat or straight features (a box,
#: a polytope, another cylinder's cap or side) its GJK stalls near contact, like the ray cast did
#: before its polish: with the absolute duality-gap criterion at 1e-15 the bisection stays within
#: 1.4e-6 of sigma* (measured), the default criterion even misjudges some pairs by 1e-2. The 1e-10
#: agreement for those pairs is checked in Rust against the dual formula
#: (crates/growpath/tests/growth_cylinders.rs).
COAL_CYLINDER_TOLERANCE = {"sphere": 1e-9, "capsule": 1e-9, "cylinder": 2e-6, "box": 2e-6, "polytope": 2e-6}


def coal_apart_exact_gap(g1, t1, g2, t2):
    """Coal's distance sign, GJK stopped on an absolute duality gap of 1e-15."""
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-15
    request.gjk_max_iterations = 1000
    request.gjk_convergence_criterion = coal.GJKConvergenceCriterion.DualityGap
    request.gjk_convergence_criterion_type = coal.GJKConvergenceCriterionType.Absolute
    return coal.distance(g1, t1, g2, t2, request, coal.DistanceResult()) > 0.0


@pytest.mark.parametrize("kinds", CYLINDER_PAIRS, ids=["-".join(k) for k in CYLINDER_PAIRS])
def test_cylinders_against_coal_bisection(kinds, monkeypatch):
    """Exact cylinders: sigma* of the binding agrees with the bisection on Coal's distance between
    the grown bodies (Coal's own cylinder), in both orders, to what Coal resolves
    (COAL_CYLINDER_TOLERANCE), and Coal's collision test agrees on which ungrown pairs are apart."""
    monkeypatch.setitem(globals(), "coal_apart", coal_apart_exact_gap)
    pairs = round_pairs(kinds, 20, 15)
    worst, apart = 0.0, 0
    for a, box_a, pa, b, box_b, pb in pairs:
        s = _core.growth_function(a, pa, b, pb)
        ref = coal_sigma(a, box_a, pa, b, box_b, pb)
        worst = max(worst, abs(s - ref) / ref, abs(_core.growth_function(b, pb, a, pa) - ref) / ref)
        if abs(s - 1.0) > 1e-7:
            separated = coal_apart(*coal_grown(a, box_a, pa, 1.0), *coal_grown(b, box_b, pb, 1.0))
            assert (s > 1.0) == separated, (kinds, s)
            apart += separated
    print(f"{kinds}: max |sigma - Coal bisection| / sigma = {worst:.2e}, {apart} of {len(pairs)} apart")
    assert worst < COAL_CYLINDER_TOLERANCE[kinds[1]] and 0 < apart < len(pairs)


def test_cylinder_spec_round_trip_and_gradient():
    """A cylinder spec comes back from convex_body_info (axis normalised, seed defaulting to the
    centre, d = sqrt(h^2 + r^2)), and its gradient agrees with central differences."""
    info = _core.convex_body_info({"type": "cylinder", "centre": [1, 2, 3], "axis": [0, 0, 2], "half_length": 0.4, "radius": 0.3})
    assert info["axis"] == [0.0, 0.0, 1.0] and info["seed"] == [1.0, 2.0, 3.0]
    assert info["half_diameter"] == pytest.approx(0.5, rel=1e-15) and info["face_normals"] == []
    again = {k: info[k] for k in ("type", "centre", "axis", "half_length", "radius", "seed")}
    assert _core.convex_body_info(again) == info
    h, worst = 1e-5, 0.0
    for a, _, pa, b, _, pb in round_pairs(("cylinder", "box"), 10, 16):
        s, ga, gb = _core.growth_function_with_gradient(a, pa, b, pb)
        assert s == _core.growth_function(a, pa, b, pb)
        for k in range(6):
            tw = np.zeros(6)
            tw[k] = h
            fa = (_core.growth_function(a, _moved(pa, tw), b, pb) - _core.growth_function(a, _moved(pa, -tw), b, pb)) / (2 * h)
            worst = max(worst, abs(fa - ga[k]) / max(1.0, np.abs(ga).max()))
    print(f"cylinder-box gradient vs central differences of the certified value: {worst:.1e}")
    assert worst < 1e-6  # the value's certified 1e-12 over h = 1e-5; Rust checks 1e-8 on exact values


def test_sphere_pair_closed_form():
    """Two spheres: |p_B + s (c_B - p_B) - p_A - s (c_A - p_A)| = s (r_A + r_B), a quadratic in s."""
    rng = np.random.default_rng(12)
    for _ in range(50):
        a, b = random_round(rng, "sphere"), random_round(rng, "sphere")
        pa, pb = random_pose(rng, 1.0), random_pose(rng, 1.0)
        w = lambda spec, pose, key: pose[:3, :3] @ np.asarray(spec[key]) + pose[:3, 3]  # noqa: E731
        d0 = w(b, pb, "seed") - w(a, pa, "seed")
        d1 = (w(b, pb, "centre") - w(b, pb, "seed")) - (w(a, pa, "centre") - w(a, pa, "seed"))
        rs = a["radius"] + b["radius"]
        # |d0 + s d1|^2 = s^2 rs^2  ->  (d1.d1 - rs^2) s^2 + 2 d0.d1 s + d0.d0 = 0, smallest s > 0
        qa, qb, qc = d1 @ d1 - rs * rs, 2 * d0 @ d1, d0 @ d0
        roots = np.roots([qa, qb, qc])
        s_ref = min(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
        assert _core.growth_function(a, pa, b, pb) == pytest.approx(s_ref, rel=1e-11)


@pytest.mark.parametrize("kinds", ROUND_PAIRS, ids=["-".join(k) for k in ROUND_PAIRS])
def test_spheres_and_capsules_coal_agrees_on_separation(kinds):
    """sigma* > 1 exactly when Coal reports the (ungrown) bodies apart."""
    pairs = round_pairs(kinds, 150, 13)
    agree, apart, grazing = 0, 0, 0
    for a, box_a, pa, b, box_b, pb in pairs:
        s = _core.growth_function(a, pa, b, pb)
        g1, t1 = coal_grown(a, box_a, pa, 1.0)
        g2, t2 = coal_grown(b, box_b, pb, 1.0)
        request = coal.DistanceRequest()
        request.gjk_tolerance = 1e-12
        dist = coal.distance(g1, t1, g2, t2, request, coal.DistanceResult())
        if abs(s - 1.0) < 1e-7 or abs(dist) < 1e-7:
            grazing += 1
            continue
        separated = dist > 0
        assert (s > 1.0) == separated, (kinds, s, dist)
        assert coal_distance(g1, t1, g2, t2)[1] == (not separated)  # Coal's collision test agrees too
        agree += 1
        apart += separated
    print(f"{kinds}: Coal agrees on {agree} pairs ({apart} apart), {grazing} grazing skipped")
    assert agree >= 140 and 20 < apart < agree - 20


def _moved(pose, t):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(t[:3]).as_matrix()
    m[:3, 3] = t[3:]
    return m @ pose


@pytest.mark.parametrize("kinds", ROUND_PAIRS, ids=["-".join(k) for k in ROUND_PAIRS])
def test_spheres_and_capsules_gradient(kinds):
    """The gradient through the binding against central differences of growth_function, and
    D^P = (d_A + d_B) max(0, 1 - sigma*) with d from convex_body_info."""
    # h: the FD noise is about 1e-12 sigma / h (the ray cast's certified tolerance), the truncation
    # h^2. The bound 5e-6 is not FD error: on curved parts the gradient uses the ray cast's final
    # normal, accurate to about sqrt(1e-12), so the gradient itself is good to ~1e-6 (measured:
    # the difference to FD stays at 4e-7 .. 1.3e-6 from h = 1e-4 down to 1e-5 for some pairs).
    h = 1e-5
    worst = 0.0
    for a, _, pa, b, _, pb in round_pairs(kinds, 15, 14):
        s, ga, gb = _core.growth_function_with_gradient(a, pa, b, pb)
        assert s == pytest.approx(_core.growth_function(a, pa, b, pb), rel=1e-12)
        for k in range(6):
            tw = np.zeros(6)
            tw[k] = h
            fa = (_core.growth_function(a, _moved(pa, tw), b, pb) - _core.growth_function(a, _moved(pa, -tw), b, pb)) / (2 * h)
            fb = (_core.growth_function(a, pa, b, _moved(pb, tw)) - _core.growth_function(a, pa, b, _moved(pb, -tw))) / (2 * h)
            scale = max(1.0, np.abs(ga).max(), np.abs(gb).max())
            worst = max(worst, abs(fa - ga[k]) / scale, abs(fb - gb[k]) / scale)
        d = _core.convex_body_info(a)["half_diameter"] + _core.convex_body_info(b)["half_diameter"]
        assert _core.penetration_growth_distance(a, pa, b, pb) == pytest.approx(d * max(0.0, 1.0 - s), rel=1e-12, abs=1e-15)
    print(f"{kinds}: gradient vs central differences: max error {worst:.2e}")
    assert worst < 5e-6


def test_body_specs_round_trip_and_errors():
    cube = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    eye, far = np.eye(4), np.eye(4)
    far[0, 3] = 3.0
    ball = {"type": "sphere", "centre": [0.0, 0.0, 0.0], "radius": 1.0}
    # the three forms of a polytope give the same value
    s = _core.growth_function(cube, [0, 0, 0], eye, cube, [0, 0, 0], far)
    assert s == _core.growth_function((cube, [0, 0, 0]), eye, {"type": "polytope", "vertices": cube, "seed": [0, 0, 0]}, far) == 3.0
    assert _core.growth_function(ball, eye, ball, far) == pytest.approx(1.5, rel=1e-12)
    info = _core.convex_body_info({"type": "capsule", "a": [0, 0, -1], "b": [0, 0, 1], "radius": 0.5})
    assert info["seed"] == [0.0, 0.0, 0.0] and info["half_diameter"] == 1.5 and info["face_normals"] == []
    assert _core.convex_body_info({"type": "polytope", "vertices": cube})["seed"] == pytest.approx([0, 0, 0])
    for bad, match in [({"type": "sphere", "center": [0, 0, 0], "radius": 1.0}, "unknown key 'center'|unknown key \"center\""),
                       ({"type": "sphere", "centre": [0, 0, 0], "radius": -1.0}, "positive"),
                       ({"type": "sphere", "centre": [0, 0, 0], "radius": 1.0, "seed": [1.0, 0, 0]}, "seed"),
                       ({"type": "capsule", "a": [0, 0, 0], "radius": 1.0}, "missing key \"b\""),
                       ({"type": "cylinder", "centre": [0, 0, 0], "axis": [0, 0, 1], "radius": 1.0}, "missing key \"half_length\""),
                       ({"type": "cylinder", "centre": [0, 0, 0], "axis": [0, 0, 0], "half_length": 1.0, "radius": 1.0}, "non-zero finite axis"),
                       ({"type": "cone", "radius": 1.0}, "unknown body type")]:
        with pytest.raises(ValueError, match=match):
            _core.growth_function(bad, eye, ball, far)
        with pytest.raises(ValueError, match=match):
            _core.validate_convex_body(bad)
    with pytest.raises(TypeError, match="body spec"):
        _core.growth_function("sphere", eye, ball, far)
    with pytest.raises(TypeError, match="radius"):
        _core.growth_function({"type": "sphere", "centre": [0, 0, 0], "radius": "big"}, eye, ball, far)
    with pytest.raises(TypeError, match="5 arguments"):
        _core.growth_function(ball, eye, ball, far, 1)


def test_serial_chain_with_spheres_and_capsules_plans_around_a_box():
    """A planar 2R arm (moving in a vertical plane: gravity along -y) whose links are a capsule
    and a capsule + sphere (the hand) swings past a box that its straight joint-space path would
    hit; the planner (both optimisers) keeps every body out of the box at the samples, checked
    again through growth_function on link_bodies()."""
    upper = {"type": "capsule", "a": [0.0, 0.0, 0.0], "b": [0.4, 0.0, 0.0], "radius": 0.04, "seed": [0.2, 0.0, 0.0]}
    fore = {"type": "capsule", "a": [0.0, 0.0, 0.0], "b": [0.3, 0.0, 0.0], "radius": 0.03}
    hand = {"type": "sphere", "centre": [0.33, 0.0, 0.0], "radius": 0.05, "seed": [0.33, 0.0, 0.0]}
    second = np.eye(4)
    second[0, 3] = 0.4
    inertia = lambda m, l: (np.diag([1e-4, m * l * l / 12, m * l * l / 12])).tolist()  # noqa: E731
    robot = _core.Robot.serial_chain(
        "round2r", ["j1", "j2"], ["revolute", "revolute"], [np.eye(4).tolist(), second.tolist()],
        [[0, 0, 1], [0, 0, 1]], [-np.pi, -np.pi], [np.pi, np.pi], [2.0, 1.0], [[0.2, 0, 0], [0.15, 0, 0]],
        [inertia(2.0, 0.4), inertia(1.0, 0.3)], [[upper], [fore, hand]], [0.0, -9.81, 0.0])
    bodies = robot.link_bodies()
    assert [[b["type"] for b in link] for link in bodies] == [["capsule"], ["capsule", "sphere"]]
    assert bodies[1][0]["seed"] == [0.15, 0.0, 0.0] and bodies[1][1] == hand  # default seed: the midpoint
    assert bodies[0][0] == upper
    # legacy (vertices, seed) tuples still build, next to dicts
    box = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)])
    mixed = _core.Robot.serial_chain(
        "mixed", ["j1"], ["revolute"], [np.eye(4).tolist()], [[0, 0, 1]], [-1.0], [1.0], [1.0], [[0, 0, 0]],
        [np.eye(3).tolist()], [[(box.tolist(), [0.0, 0.0, 0.0]), hand]], [0.0, 0.0, -9.81])
    assert [b["type"] for b in mixed.link_bodies()[0]] == ["polytope", "sphere"]
    with pytest.raises(ValueError, match="link 0, body 1"):
        _core.Robot.serial_chain("bad", ["j1"], ["revolute"], [np.eye(4).tolist()], [[0, 0, 1]], [-1.0], [1.0], [1.0], [[0, 0, 0]],
                                 [np.eye(3).tolist()], [[hand, dict(hand, radius=0.0)]], [0.0, 0.0, -9.81])

    # The obstacle: a box on the straight path of the hand, from q = (-0.9, 0) to (0.9, 0).
    half = np.array([0.06, 0.06, 0.2])
    obstacle = (box / 0.05 * half).tolist()
    pose = np.eye(4)
    pose[:3, 3] = [0.72, 0.0, 0.0]
    seed = [-0.03, 0.0, 0.0]
    planner = _core.Planner(robot, [("box", obstacle, pose.tolist(), seed)], ([-0.9, 0.0], [0, 0], [0, 0]), ([0.9, 0.0], [0, 0], [0, 0]),
                            [50.0, 20.0], [6.0, 6.0], [500.0, 500.0], 1.0, 8, 40)
    guess = planner.sample(planner.initial_guess())

    def worst_sigma(q_samples):
        worst = np.inf
        for q in q_samples:
            for link_bodies, link_pose in zip(bodies, _core.forward_kinematics(robot, list(q))):
                for spec in link_bodies:
                    worst = min(worst, _core.growth_function(spec, link_pose, (obstacle, seed), pose))
        return worst

    assert worst_sigma(guess["q"]) < 0.9  # the initial guess goes through the box
    for method in ("fast", "paper"):
        solution = planner.solve(method=method)
        assert solution["converged"], (method, solution["message"])
        assert solution["cost"]["J_o"] < 1e-5
        path = planner.sample(solution["free"])
        assert worst_sigma(path["q"]) > 1.0 - 1e-3
        assert np.allclose(path["q"][0], [-0.9, 0.0]) and np.allclose(path["q"][-1], [0.9, 0.0])
