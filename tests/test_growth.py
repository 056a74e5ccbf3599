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
        if boxes is not None:
            hea, la, heb, lb = boxes
            g1, t1 = coal.Box(2 * hea), coal_transform(pa @ la)
            g2, t2 = coal.Box(2 * heb), coal_transform(pb @ lb)
        else:
            g1, t1 = coal_convex(va), coal_transform(pa)
            g2, t2 = coal_convex(vb), coal_transform(pb)
        dist, collision = coal_distance(g1, t1, g2, t2)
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
