"""training/time_optimal.py: the CasADi model of the URDF agrees with the simulator's own reference dynamics
and kinematics, the verifier is the simulator's verdict, the 25 ms grid is exact, and the CLI refuses bad
input naming the field before any optimisation (writing nothing)."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi", reason="casadi: make deps installs it")

from ffm import sim as ffsim  # noqa: E402
from ffm.training import scenarios as S  # noqa: E402
from ffm.training import time_optimal as T  # noqa: E402

FAR = dict(target_pos=[40, 40, 40], obstacle_pos=[-40, 40, 40])


@pytest.fixture(scope="module")
def model():
    return T.ArmModel()


def test_the_model_is_the_simulators_urdf(model):
    s = ffsim.Simulator()
    assert np.array_equal(model.effort, s.effort_limits())
    # the self pairs are the simulator's own list, in its Clearances.self_pairs order
    assert model.self_pairs == ffsim.self_pairs()
    # the joint-rate bound: the URDF's velocity attribute, inside what the flight runtime accepts
    from ffm.obs import ObsLayout
    vel = next(f for f in ObsLayout().fields if f[0] == "joint_vel")
    assert model.velocity.shape == (6,) and np.all(model.velocity > 0) and np.all(model.velocity <= vel[6])
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(-1.2, 1.2, 6)
        s.reset(ffsim.default_scenario(initial_joint_pos=q, **FAR), 0)
        h_free, h_fixed = s.reference_joint_inertia()
        assert np.allclose(np.array(model.H_free(q)), h_free, rtol=1e-9, atol=1e-9)
        assert np.allclose(np.array(model.H_fixed(q)), h_fixed, rtol=1e-9, atol=1e-9)
        st = s.state()
        x = np.concatenate([q, np.zeros(6), [1, 0, 0, 0]])
        ee_p, ee_q, base_p, c0, c1 = (np.array(v) for v in model.world(x, T._world_com(s, st)))
        assert np.allclose(ee_p.ravel(), st.ee_pos, atol=1e-9)
        assert abs(abs(float(ee_q.ravel() @ st.ee_quat)) - 1) < 1e-9
        for i in range(6):
            cap = s.capsule(i + 1)
            assert np.allclose(c0[:, i], cap.p0[:], atol=1e-9) and np.allclose(c1[:, i], cap.p1[:], atol=1e-9)
            assert model.capsule_radii[i] == pytest.approx(cap.radius)


def test_the_model_dynamics_follow_the_reference_rollout(model):
    q0 = np.array([0.02, -0.03, 0.04, 0.0, 0.01, -0.02])
    s = ffsim.Simulator()
    s.reset(ffsim.default_scenario(initial_joint_pos=q0, **FAR), 0)
    com0 = T._world_com(s, s.state())
    u = np.tile([[6.0, -6.0, 6.0, 3.0, -3.0, 3.0]], (60, 1)) * np.sign(np.sin(np.arange(60) / 9.0 + 0.1))[:, None]
    ref = s.reference_rollout(u, 1e-3)
    F = model.rk4(None, n_sub=2)
    x = np.concatenate([q0, np.zeros(6), [1, 0, 0, 0]])
    for k in range(60):
        x = np.array(F(x, u[k], T.CONTROL_DT)).ravel()
    q_ref = ref[-1, ffsim.field_slice("joint_pos")]
    assert np.abs(q_ref - q0).max() > 1.0                      # it moved a lot
    assert np.abs(x[:6] - q_ref).max() < 1e-3
    assert np.abs(np.array(model.world(x, com0)[0]).ravel() - ref[-1, ffsim.field_slice("ee_pos")]).max() < 1e-3
    # the base turns as the reference's does (zero momentum): the attitude is the model's, not assumed
    bq = ref[-1, ffsim.field_slice("base_quat")]
    assert 1 - abs(float(x[12:] @ bq) / np.linalg.norm(x[12:])) < 1e-8 and abs(bq[0]) < 1 - 1e-7


def _euler_lagrange_qdd(model):
    """The former model's joint accelerations, built here from the model's H*(q) (model.H_free): the
    Euler-Lagrange equations of 0.5 qd' H*(q) qd with the velocity term differentiated out of H*,
    Hdot qd - dT/dq by jtimes and gradient (what ArmModel did before session 13)."""
    import casadi as ca
    q, qd, u = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("u", 6)
    Hs = model.H_free(q)
    pmom = Hs @ qd
    cor = ca.jtimes(pmom, q, qd) - ca.gradient(0.5 * ca.dot(qd, pmom), q)
    return ca.Function("qdd_el", [q, qd, u], [ca.solve(Hs, u - cor)])


def test_the_newton_euler_bias_is_the_euler_lagrange_term(model):
    """The velocity-product term by Newton-Euler on the full free-floating system, reduced at zero momentum
    (T._newton_euler_bias, c* = c_m - X' c_b), gives the dynamics of the Euler-Lagrange form to 1e-12 relative
    at 20 random states, with the bounds' torques and with none (then qdd is the bias term alone)."""
    old = _euler_lagrange_qdd(model)
    rng = np.random.default_rng(13)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 6)
        qd = rng.uniform(-1, 1, 6) * model.velocity
        qb = rng.normal(size=4)
        x = np.concatenate([q, qd, qb])
        for u in (rng.uniform(-1, 1, 6) * model.effort, np.zeros(6)):
            new = np.array(model.f(x, u)).ravel()
            ref = np.array(old(q, qd, u)).ravel()
            assert np.array_equal(new[:6], qd)
            assert np.abs(new[6:12] - ref).max() <= 1e-12 * np.abs(ref).max(), (q, qd, u)


def test_the_grid_is_whole_control_steps_and_zoh_repeats_each_torque():
    for t in (0.3, 4.01, 5.55, 6.9):
        n, k = T._grid(t, 10, 24)
        assert 10 <= n <= 24 and n * k * T.CONTROL_DT >= t - 1e-12
        assert n * k * T.CONTROL_DT < t + 0.2
    sol = T.Solution(True, 0.5, np.arange(15, dtype=float).reshape(5, 3).repeat(2, axis=1), np.zeros((16, 6)),
                     "x", steps=(3, 4, 2, 2))
    u = T.zoh(sol)
    assert u.shape == (16, 6) and (u[:4] == sol.torques[0]).all() and (u[12:14] == sol.torques[3]).all()


def test_verify_is_the_simulators_verdict():
    pb = T.load_problem(S.set_files("benchmark")[0])
    r = T.verify(pb, np.zeros((0, 6)), steps=40)        # no torque: the arm stays where it starts
    assert r["steps"] == 40 and r["strict_success"] is False and r["strict_time_to_capture_s"] is None
    assert r["verdict_name"] == "NO_CAPTURE" and r["min_distance_m"] > 0.3


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ffm.training.time_optimal", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_a_scaled_joint_rate_bound_is_the_urdfs_times_the_scale_and_named_in_the_method(model):
    slow = T.ArmModel(rate_scale=0.1)
    assert np.allclose(slow.velocity, 0.1 * model.velocity) and model.rate_scale == 1.0
    full = T.method_name("flown", "smooth", True, "exact")
    assert T.method_name("flown", "smooth", True, "exact", 1.0) == full and "x 0.1" not in full
    assert "joint-rate bound x 0.1;" in T.method_name("flown", "smooth", True, "exact", 0.1)
    for bad in (0.0, -1.0, 1.01, float("nan")):
        with pytest.raises(T.TimeOptimalError, match="rate_scale"):
            T.ArmModel(rate_scale=bad)


def test_help():
    p = _cli("--help")
    assert p.returncode == 0 and "time-optimal" in p.stdout.lower() and "--every" in p.stdout


@pytest.mark.parametrize("args, field", [(["--every", "0"], "--every"), (["--limit", "-1"], "--limit"),
                                         (["--set", "training"], "--set"), (["--guess", "x"], "--guess"),
                                         (["--obstacle", "x"], "--obstacle"), (["--max-iter", "0"], "--max-iter"),
                                         (["--hessian", "bfgs"], "--hessian"),
                                         (["--joint-rate-scale", "0"], "--joint-rate-scale"),
                                         (["--joint-rate-scale", "1.5"], "--joint-rate-scale"),
                                         (["--joint-rate-scale", "nan"], "--joint-rate-scale"),
                                         (["--jobs", "0"], "--jobs"),
                                         (["--smooth-rates", "-1"], "--smooth-rates"),
                                         (["--smooth-torques", "inf"], "--smooth-torques"),
                                         (["--time-slack", "2"], "--time-slack")])
def test_bad_options_are_named(tmp_path, args, field):
    out = tmp_path / "t.csv"
    p = _cli(*args, "--out", out)
    assert p.returncode == 2 and p.stderr.strip().splitlines()[-1].startswith(f"error: {field}:"), p.stderr
    assert not out.exists()


def test_a_bad_scenario_is_named_before_any_optimisation(tmp_path):
    good = S.set_files("benchmark")[0].read_text()
    bad = tmp_path / "bad.scenario"
    bad.write_text("\n".join(ln for ln in good.splitlines() if not ln.startswith("obstacle_radius")) + "\n")
    out = tmp_path / "t.csv"
    p = _cli("--scenarios", S.set_files("benchmark")[0], bad, "--out", out, "--no-progress")
    assert p.returncode == 2 and "obstacle_radius" in p.stderr and str(bad) in p.stderr, p.stderr
    assert not out.exists()


def test_the_csv_has_the_columns(tmp_path):
    out = tmp_path / "t.csv"
    T.write_csv(out, [{"scenario": "000.scenario", "time_to_capture_s": 4.2, "status": "verified"}])
    lines = out.read_text().splitlines()
    assert lines[0].split(",") == T.COLUMNS and lines[1].startswith("000.scenario,4.2,verified")


def _seg_dist(p0, p1, c):
    d = p1 - p0
    t = np.clip((c - p0) @ d / (d @ d), 0, 1)
    return float(np.linalg.norm(p0 + t * d - c))


def test_the_smooth_obstacle_constraint_is_never_optimistic_and_at_most_s2_over_2r_conservative(model):
    """The sampled squared distances (issue 15's smooth constraint): for every segment and centre, the true
    segment distance d satisfies d <= min sampled distance <= sqrt(d^2 + (s/2)^2); so the rows
    |p - c|^2 - (R^2 + (s/2)^2) >= 0 imply d >= R, and a d above sqrt(R^2 + (s/2)^2) satisfies them."""
    import casadi as ca
    rng = np.random.default_rng(7)
    assert sorted(set(model.capsule_lengths)) == [0.2, 0.25, 0.75]
    worst_extra = 0.0
    for L in model.capsule_lengths:
        f = T.capsule_samples(L)
        s = L * (f[1] - f[0])
        assert f[0] == 0 and f[-1] == 1 and s <= T.SAMPLE_SPACING + 1e-12
        for _ in range(300):
            p0 = rng.normal(size=3)
            u = rng.normal(size=3)
            p1 = p0 + L * u / np.linalg.norm(u)
            c = p0 + rng.uniform(-0.5, 1.5) * (p1 - p0) + rng.normal(scale=0.3, size=3)
            d = _seg_dist(p0, p1, c)
            ds = math.sqrt(T.sampled_min_sq_dist(p0, p1, c, f))
            assert d - 1e-12 <= ds <= math.sqrt(d * d + (s / 2) ** 2) + 1e-12
            R = d * rng.uniform(0.5, 1.5)
            rows = [float(r) for r in T._smooth_obstacle_rows(ca.DM(p0), ca.DM(p1), ca.DM(c), f, R, L)]
            if min(rows) >= 0:
                assert d >= R - 1e-12                                   # never optimistic
            if d >= math.sqrt(R * R + (s / 2) ** 2) + 1e-12:
                assert min(rows) >= 0                                   # bounded conservatism
        # what it costs at the smallest required distance of these scenarios (capsule 0.05 + obstacle 0.08 + 0.01)
        R = 0.14
        worst_extra = max(worst_extra, math.sqrt(R * R + (s / 2) ** 2) - R)
    assert worst_extra <= (T.SAMPLE_SPACING / 2) ** 2 / (2 * 0.14) + 1e-12 and worst_extra < 0.014


def _planes_feasible(model, q, margin):
    """Whether separating planes satisfying _self_rows exist at the one configuration q (IPOPT on the rows
    alone: with q fixed they are linear in the planes but for |n| <= 1, a convex problem)."""
    import casadi as ca
    opti = ca.Opti()
    rows = T._self_rows(opti, model, ca.DM(q).reshape((6, 1)), np.asarray(q, float).reshape(6, 1), margin)
    opti.subject_to(ca.vertcat(*rows) >= 0)
    opti.minimize(0)
    opti.solver("ipopt", {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 500})
    try:
        opti.solve()
        return True
    except RuntimeError:
        return False


def test_the_self_collision_planes_exist_exactly_when_every_pair_clears_the_margin(model):
    """The self-collision rows (separating planes, one per pair and node): on the simulator's own geometry
    and pairs (Simulator.clearances().self_pairs, the verdict's), a configuration whose every pair clears
    the margin by 5 mm admits planes, and one with a pair closer than the margin less 5 mm admits none."""
    kin = S.Kinematics()
    rng = np.random.default_rng(3)
    clear, close = [], []
    while len(clear) < 4 or len(close) < 4:
        q = rng.uniform(-math.pi, math.pi, 6)
        pairs = np.array(kin.reset(q).clearances().self_pairs[:])
        assert len(pairs) == len(model.self_pairs) == 15
        if pairs.min() > T.SELF_MARGIN + 0.005 and len(clear) < 4:
            clear.append(q)
        elif pairs.min() < T.SELF_MARGIN - 0.005 and len(close) < 4:
            close.append(q)
    assert all(_planes_feasible(model, q, T.SELF_MARGIN) for q in clear)
    assert not any(_planes_feasible(model, q, T.SELF_MARGIN) for q in close)
    # the fixed planes (stage 2's: through the guess's closest points), a sufficient condition: they hold at
    # a clear pose and some row fails at a close one
    import casadi as ca

    def fixed_rows_min(q, margin):
        rows = T._self_rows(ca.Opti(), model, ca.DM(q).reshape((6, 1)), np.asarray(q).reshape(6, 1), margin, "fixed")
        return min(float(r) for r in rows)
    assert all(fixed_rows_min(q, T.SELF_MARGIN / 2) >= 0 for q in clear)
    assert all(fixed_rows_min(q, T.SELF_MARGIN) < 0 for q in close)
    with pytest.raises(T.TimeOptimalError, match="planes"):
        T._self_rows(ca.Opti(), model, ca.DM(clear[0]).reshape((6, 1)), clear[0].reshape(6, 1), 0.02, "loose")
    # the nearest points it starts the planes from give the simulator's pair distances
    r = [0.0] + list(model.capsule_radii)
    for q in clear + close:
        pairs = np.array(kin.reset(q).clearances().self_pairs[:])
        for j, ((a, b), (pa, pb)) in enumerate(zip(model.self_pairs, T._closest_pair(model, q))):
            if pairs[j] > -r[a] - r[b] + 1e-6:       # not the segments crossing (the box: a point inside it)
                assert abs(np.linalg.norm(pa - pb) - r[a] - r[b] - pairs[j]) < 1e-9


def test_the_flown_guess_starts_at_the_start_and_clears_the_obstacle_at_every_node(model):
    """The initial guess from the hold-and-avoid teacher's flight: it is the scenario's start at node 0,
    the flown states at the nodes, torques within the bounds, and every node satisfies the smooth obstacle
    rows with the optimiser's margin (what the obstacle-free homotopy stage does not need and the second
    stage does); it is not dynamically consistent (mean torques): the NLP closes the defects."""
    pb = T.load_problem(S.set_files("benchmark")[0])
    n1, n2 = 16, 4
    Xg, Ug, T1, Th, fl = T.flown_guess(pb, n1, n2)
    assert fl["result"]["collision"] is False
    assert Xg.shape == (16, n1 + n2 + 1) and Ug.shape == (6, n1 + n2)
    assert np.array_equal(Xg[:, 0], np.concatenate([pb.q0, np.zeros(6), [1, 0, 0, 0]]))
    assert np.all(np.abs(Ug) <= model.effort[:, None] + 1e-12)
    d_at_entry = np.interp(T1, np.arange(len(fl["d"])) * T.CONTROL_DT, fl["d"])
    assert 0.4 < T1 < 10 and d_at_entry <= 0.05 + 1e-9
    _, _, _, c0, c1 = (np.array(v) for v in model.world.map(n1 + n2 + 1)(Xg, np.tile(pb.com0[:, None], (1, n1 + n2 + 1))))
    nc = len(model.capsule_radii)
    for k in range(n1 + n2 + 1):
        for i in range(nc):
            req = model.capsule_radii[i] + pb.obstacle_radius + 0.01
            L = model.capsule_lengths[i]
            f = T.capsule_samples(L)
            half = L * (f[1] - f[0]) / 2
            assert T.sampled_min_sq_dist(c0[:, k * nc + i], c1[:, k * nc + i], pb.obstacle_pos, f) >= req ** 2 + half ** 2
    # the homotopy's test of an obstacle-free solution (obstacle inactive: no second solve) agrees
    assert T.obstacle_slack(model, pb, Xg) > 0
    far = T.Problem(**{**pb.__dict__, "obstacle_pos": c0[:, 3 * nc + 2] + np.array([0.0, 0.0, 0.01])})
    assert T.obstacle_slack(model, far, Xg) < 0                 # an obstacle on link 3 at node 3 is seen


@pytest.mark.parametrize("kw, field", [({"guess": "random"}, "guess"), ({"obstacle": "box"}, "obstacle")])
def test_optimise_names_a_bad_choice(model, kw, field):
    pb = T.load_problem(S.set_files("benchmark")[0])
    with pytest.raises(T.TimeOptimalError, match=f"^{field}:"):
        T.optimise(model, pb, **kw)


def test_resume_keeps_the_rows_of_the_same_method_and_optimises_nothing_else(tmp_path):
    out = tmp_path / "t.csv"
    first = S.set_files("benchmark")[0]
    method = T.method_name("flown", "smooth", True, "exact")
    T.write_csv(out, [{"scenario": first.name, "time_to_capture_s": 4.2, "status": "verified", "method": method,
                       "time_estimate_s": 6.446}])
    p = _cli("--scenarios", first, "--out", out, "--resume", "--no-progress")
    assert p.returncode == 0, p.stderr
    assert "1 of 1 verified, median time to capture 4.20 s" in p.stdout
    assert out.read_text().splitlines()[1].startswith(f"{first.name},4.2,verified")
    foreign = tmp_path / "f.csv"
    foreign.write_text("a,b\n1,2\n")
    p = _cli("--scenarios", first, "--out", foreign, "--resume", "--no-progress")
    assert p.returncode == 2 and p.stderr.strip().splitlines()[-1].startswith("error: --resume:"), p.stderr
    assert foreign.read_text() == "a,b\n1,2\n"


def _fake_solve(path):
    """A stand-in for run_one: which process solved which file."""
    import os
    return {"scenario": Path(path).name, "pid": os.getpid()}


def test_jobs_solve_in_worker_processes_and_keep_the_file_order(tmp_path):
    """--jobs N: every scenario not already done is solved once, in forked workers (not this process), and the rows
    reach the CSV writer after each one, in the files' order whatever order they finish in; done rows are kept."""
    import os
    files = [tmp_path / f"{i:03d}.scenario" for i in range(6)]
    done = {"002.scenario": {"scenario": "002.scenario", "pid": -1}}
    seen = []
    rows = T.solve_rows(files, _fake_solve, done, lambda r: seen.append([x["scenario"] for x in r]), jobs=2)
    assert [r["scenario"] for r in rows] == [f.name for f in files]
    assert rows[2]["pid"] == -1                                    # kept, not solved again
    pids = {r["pid"] for r in rows} - {-1}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert len(seen) == 6 and seen[0] == ["002.scenario"] and seen[-1] == [f.name for f in files]
    for got in seen:                                               # always a subsequence of the file order
        assert got == [f.name for f in files if f.name in got]
    serial = T.solve_rows(files, _fake_solve, {}, lambda r: None, jobs=1)
    assert {r["pid"] for r in serial} == {os.getpid()}


def test_a_solved_stage1_is_kept_and_read_back_without_pickle(tmp_path):
    rng = np.random.default_rng(1)
    s1 = T.Solution(True, 4.448, rng.normal(size=(20, 6)), rng.normal(size=(16, 21)), "solved", 0.278, 0.25,
                    iterations=139, cpu_s=509.7)
    path = tmp_path / "000.scenario-stage1-x.npz"
    assert T.load_stage1(path) is None
    T.save_stage1(path, s1)
    r = T.load_stage1(path)
    assert r.ok and r.entry_s == s1.entry_s and (r.h1, r.h2, r.iterations) == (0.278, 0.25, 139)
    assert np.array_equal(r.states, s1.states) and np.array_equal(r.torques, s1.torques)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]       # no temporary file left


def test_the_compiled_dynamics_are_the_virtual_machines():
    """compile_dynamics (gcc through CasADi's jit) changes how model.f is evaluated, not what it is: the
    state derivative and its forward and reverse derivatives (what the NLP's Jacobian and Hessian call; the
    jit compiles those too) at 10 random states equal the uncompiled ones to 1e-12 relative."""
    vm, compiled = T.ArmModel(), T.ArmModel()
    T.compile_dynamics(compiled)
    fwd = vm.f.forward(1), compiled.f.forward(1)
    rev = vm.f.reverse(1), compiled.f.reverse(1)
    rng = np.random.default_rng(14)
    for _ in range(10):
        x = np.concatenate([rng.uniform(-math.pi, math.pi, 6), rng.uniform(-1, 1, 6) * vm.velocity, rng.normal(size=4)])
        u = rng.uniform(-1, 1, 6) * vm.effort
        dx, du, adj = rng.normal(size=16), rng.normal(size=6), rng.normal(size=16)
        a, b = np.array(vm.f(x, u)).ravel(), np.array(compiled.f(x, u)).ravel()
        pairs = [(a, b),
                 (fwd[0](x, u, a, dx, du), fwd[1](x, u, b, dx, du)),
                 (np.hstack([np.array(m).ravel() for m in rev[0](x, u, a, adj)]),
                  np.hstack([np.array(m).ravel() for m in rev[1](x, u, b, adj)]))]
        for ref, got in pairs:
            ref, got = np.array(ref).ravel(), np.array(got).ravel()
            assert ref.size == got.size and np.abs(ref - got).max() <= 1e-12 * np.abs(ref).max()
    # CasADi caches derivatives by weak reference: without keep_derivatives they are freed (and compiled again
    # by the next solve) once nobody holds them
    assert T.keep_derivatives(compiled) == 2 and T.keep_derivatives(vm) == 0
    del fwd, rev
    import gc
    gc.collect()
    assert sorted(compiled.f.cache()) == ["adj1_f", "fwd1_f"] and vm.f.cache() == {}


def test_resume_keeps_only_verified_rows_of_the_same_method():
    m = T.method_name("flown", "smooth", True, "exact")
    rows = [{"scenario": "000.scenario", "status": "verified", "method": m},
            {"scenario": "010.scenario", "status": "verified (held by hold-avoid after the torques)", "method": m},
            {"scenario": "020.scenario", "status": "not verified (collision)", "method": m},
            {"scenario": "030.scenario", "status": "no solution (stage 2: Infeasible_Problem_Detected)", "method": m},
            {"scenario": "040.scenario", "status": "verified", "method": m + "; other"}]
    assert sorted(T.kept_rows(rows, m)) == ["000.scenario", "010.scenario"]


def test_the_hand_over_counts_only_an_entry_the_optimised_torques_made():
    strict = {"strict_success": True, "strict_time_to_capture_s": 4.9}
    miss = {"strict_success": False, "strict_time_to_capture_s": float("nan")}
    assert T.handed_over(miss, strict, 196)              # entered at 4.9 s, the torques fly to 4.9 s
    assert not T.handed_over(miss, strict, 195)          # the torques end at 4.875 s: the teacher's entry
    assert not T.handed_over(strict, strict, 300)        # the plain replay is strict already: no hand-over
    assert not T.handed_over(miss, miss, 300)


def test_verify_hands_over_to_hold_avoid_after_the_torques():
    """With no torques at all, the hand-over is HoldAvoid's own flight of the scenario (strict on 000), and
    handed_over refuses it: the entry is the teacher's, not an optimised one. Zero torque does nothing."""
    pb = T.load_problem(S.set_files("benchmark")[0])
    none = np.zeros((0, 6))
    r_zero, r_hold = T.verify(pb, none), T.verify(pb, none, hold="hold-avoid")
    assert not r_zero["strict_success"] and r_zero["min_distance_m"] > 0.3
    assert r_hold["strict_success"] and r_hold["strict_time_to_capture_s"] > 5.0
    assert not T.handed_over(r_zero, r_hold, 0)
    with pytest.raises(T.TimeOptimalError, match="^hold:"):
        T.verify(pb, none, hold="teacher")


def test_the_retry_rows_see_a_link_pass_through_the_obstacle_between_two_nodes():
    """obstacle_states' points between the nodes: two nodes with the shoulder at -0.5 and +0.5 rad clear an
    obstacle placed where link 3 is half-way between them; the nodes' rows say clear, the retry's catch it."""
    model = T.ArmModel()
    pb = T.load_problem(T.REPO / "sim_ode" / "scenarios" / "benchmark" / "000.scenario")
    xa = np.concatenate([pb.q0, np.zeros(6), [1, 0, 0, 0]])
    xb = xa.copy()
    xa[1], xb[1] = -0.5, 0.5
    X = np.stack([xa, xa, xb], axis=1)
    mid = T.obstacle_states(X, 1)
    assert mid.shape == (16, 4) and np.allclose(mid[:, 3], (xa + xb) / 2)     # nodes 1, 2, then the points
    _, _, _, c0, c1 = (np.array(v) for v in model.world(mid[:, 3], pb.com0))
    nc = len(model.capsule_radii)
    pb.obstacle_pos = (c0[:, 2] + c1[:, 2]) / 2          # link 3's centre, half-way
    pb.obstacle_radius = 0.05
    assert T.obstacle_slack(model, pb, X) > 0                 # the nodes: clear
    assert T.obstacle_slack(model, pb, X, between=3) < 0      # between them: through it
    q = T.obstacle_states(X, 3)[12:16]
    assert np.allclose(np.linalg.norm(q, axis=0), 1.0) and nc == 6


def _fake_solution(steps=(2, 3, 1, 2)):
    s = T.Solution(True, 0.15, np.zeros((steps[0] + steps[2], 6)), np.zeros((16, 4)), "solved", 0.075, 0.05,
                   steps=steps)
    return s


@pytest.mark.parametrize("collides, expect_status, expect_calls", [
    ([True, False], "verified (obstacle rows between nodes)", [0, 3]),      # the retry's torques are clean
    ([True, True], "not verified (collision; obstacle rows between nodes)", [0, 3]),
    ([False], "verified", [0]),                                             # no collision: no retry
])
def test_a_replay_through_the_obstacle_is_optimised_again_with_rows_between_the_nodes(
        tmp_path, monkeypatch, collides, expect_status, expect_calls):
    calls, plans = [], []
    monkeypatch.setattr(T, "optimise", lambda *a, ob_between=0, **k: (calls.append(ob_between) or
                                                                        (_fake_solution(), _fake_solution())))

    def verify(pb, u, hold="zero"):
        c = collides[len(calls) - 1]
        return {"strict_success": not c, "collision": c, "min_obstacle_clearance_m": -0.1 if c else 0.05,
                "strict_time_to_capture_s": 0.1, "verdict_name": "COLLISION" if c else "DOCKED",
                "strict_longest_hold_s": 1.0, "min_self_clearance_m": 0.02, "min_distance_m": 0.01}
    monkeypatch.setattr(T, "verify", verify)
    monkeypatch.setattr(T, "write_plan", lambda d, pb, u: plans.append(len(u)))
    row = T.run_one(T.ArmModel(), T.REPO / "sim_ode" / "scenarios" / "benchmark" / "000.scenario",
                    plans_dir=tmp_path)
    assert calls == expect_calls and row["status"] == expect_status
    assert plans == ([2 * 3 + 1 * 2] if T.is_verified(expect_status) else [])   # a plan for verified rows only


def test_a_mission_target_beyond_the_benchmarks_7_s_is_planned_but_not_beyond_the_episode(tmp_path):
    """load_problem takes the distribution's rules with the estimate's cap at PLAN_MAX_ESTIMATE_S (9 s: the 10 s
    episode less the 1 s hold): the paper's own target (7.47 s) can be planned; the benchmark's cap is 7 s."""
    pb = T.load_problem(T.REPO / "sim_ode" / "scenarios" / "paper.scenario")
    assert 7.0 < pb.time_estimate_s < T.PLAN_MAX_ESTIMATE_S
    assert T.PLAN_MAX_ESTIMATE_S == 9.0


def test_a_plan_radius_is_the_obstacle_the_optimiser_and_the_guess_see_never_less_than_the_files(model):
    """--plan-obstacle-radius R: the optimisation's obstacle is R about the same centre (a route that depends
    only on what the flight observation carries), the replay still flies the file's scenario, the method
    column says so (another cache key, another --resume method), and R below the file's radius is refused."""
    pb = T.load_problem(S.set_files("benchmark")[0])
    assert pb.obstacle_radius < 0.2
    big = T.with_plan_radius(pb, 0.2)
    assert big.obstacle_radius == 0.2 and big.scenario is pb.scenario and float(big.scenario.obstacle_radius) < 0.2
    assert T.with_plan_radius(pb, None) is pb
    m = T.method_name("flown", "smooth", True, "exact", 0.1, 0.85, 0.2)
    assert m.endswith("obstacle planned as radius 0.2 m") and m != T.method_name("flown", "smooth", True, "exact", 0.1, 0.85)
    with pytest.raises(T.TimeOptimalError, match="smaller than its obstacle"):
        T.with_plan_radius(pb, pb.obstacle_radius - 0.01)
    # the flown guess avoids the larger sphere: its nodes clear R (not just the file's radius)
    n1, n2 = 16, 4
    Xg, _, _, _, fl = T.flown_guess(big, n1, n2)
    assert fl["result"]["collision"] is False
    _, _, _, c0, c1 = (np.array(v) for v in model.world.map(n1 + n2 + 1)(Xg, np.tile(big.com0[:, None], (1, n1 + n2 + 1))))
    nc = len(model.capsule_radii)
    worst = min(math.sqrt(T.sampled_min_sq_dist(c0[:, k * nc + i], c1[:, k * nc + i], big.obstacle_pos,
                                                T.capsule_samples(model.capsule_lengths[i])))
                - model.capsule_radii[i] for k in range(n1 + n2 + 1) for i in range(nc))
    assert worst >= 0.2, worst


def test_a_plan_radius_below_a_files_is_named_before_any_optimisation(tmp_path):
    out = tmp_path / "t.csv"
    p = _cli("--scenarios", S.set_files("benchmark")[0], "--plan-obstacle-radius", "0.01", "--out", out, "--no-progress")
    assert p.returncode == 2 and "--plan-obstacle-radius 0.01 m is smaller" in p.stderr, p.stderr
    assert not out.exists()


def _reachable_problem(model):
    """A target the arm reaches in 0.5 s from a near-zero start (a bang-bang torque's end pose), the obstacle far
    away: a fixed-time problem small enough (4 + 2 intervals) to solve in a test."""
    q0 = np.array([0.02, -0.03, 0.04, 0.0, 0.01, -0.02])
    s = ffsim.Simulator()
    s.reset(ffsim.default_scenario(initial_joint_pos=q0, **FAR), 0)
    com0 = T._world_com(s, s.state())
    F = model.rk4(None, n_sub=2)
    u = np.array([0.0, 0.0, 0.0, 0.6, -0.6, 0.3])
    x, xs, us = np.concatenate([q0, np.zeros(6), [1, 0, 0, 0]]), [], []
    for k in range(6):                      # 4 x 0.125 s accelerating, then 2 x 0.125 s braking to rest-ish
        xs.append(x)
        uk = u if k < 2 else (-u if k < 4 else np.zeros(6))
        us.append(uk)
        x = np.array(F(x, uk, 0.125)).ravel()
    xs.append(x)
    p, qt = (np.array(v).ravel() for v in model.world(x, com0)[:2])
    pb = T.Problem("reach", q0, x[:6], p, qt, np.array(FAR["obstacle_pos"], float), 0.1, com0, 1.0, None)
    return pb, (np.array(xs).T, np.array(us).T)


def test_smoothing_is_off_by_default_validated_and_named_in_the_method_and_the_stage2_cache():
    plain = T.method_name("flown", "smooth", True, "exact", 0.1, 0.85, 0.2)
    assert T.method_name("flown", "smooth", True, "exact", 0.1, 0.85, 0.2, T.Smoothing()) == plain
    sm = T.Smoothing(rates=0.1, torque_steps=0.2, time_slack=0.1)
    named = T.method_name("flown", "smooth", True, "exact", 0.1, 0.85, 0.2, sm)
    assert named.startswith(plain + "; ") and "smooth rates 0.1, torque steps 0.2, time slack 0.1" in named
    s1 = Path("x/000.scenario-stage1-abc.npz")
    assert T.stage2_cache(s1) == T.stage2_cache(s1, T.Smoothing()) == Path("x/000.scenario-stage2-abc.npz")
    other = T.stage2_cache(s1, T.Smoothing(rates=0.2))
    free = T.Smoothing(rates=0.1, torque_steps=0.2, time_slack=0.1, free_planes=True)
    assert T.Smoothing(free_planes=True).active and "free planes" in free.tag() and "free planes" not in sm.tag()
    caches = {T.stage2_cache(s1), T.stage2_cache(s1, sm), other, T.stage2_cache(s1, free)}
    assert T.stage2_cache(s1, sm).parent == s1.parent and len(caches) == 4
    for kw, field in (({"rates": -1.0}, "rates"), ({"torque_steps": float("nan")}, "torque_steps"),
                      ({"time_slack": 1.5}, "time_slack")):
        with pytest.raises(T.TimeOptimalError, match=f"smoothing {field}:"):
            T.Smoothing(**kw)


def test_smoothing_terms_move_a_fixed_time_solution_toward_less_joint_motion_and_smoother_torque(model):
    """The same fixed-time problem (the plan's stage 2) solved with and without the terms: both feasible; with the
    joint-rate term the solution's rates are smaller, with the torque-step term its torque steps are."""
    pb, guess = _reachable_problem(model)
    kw = dict(margin_d=0.04, margin_theta_deg=4.0, free_time=False, n_sub=2, obstacle="none", hessian="exact",
              max_iter=200)
    plain = T._solve(model, pb, 4, 2, 0.125, 0.125, guess, **kw)
    rates = T._solve(model, pb, 4, 2, 0.125, 0.125, guess, smooth=T.Smoothing(rates=10.0), **kw)
    steps = T._solve(model, pb, 4, 2, 0.125, 0.125, guess, smooth=T.Smoothing(torque_steps=10.0), **kw)
    assert plain.ok and rates.ok and steps.ok, (plain.status, rates.status, steps.status)
    sq_rates = lambda s: float(np.sum((s.states[6:12] / model.velocity[:, None]) ** 2))
    sq_steps = lambda s: float(np.sum((np.diff(s.torques, axis=0) / model.torque_limit) ** 2))
    assert sq_rates(rates) < 0.9 * sq_rates(plain), (sq_rates(rates), sq_rates(plain))
    assert sq_steps(steps) < 0.9 * sq_steps(plain), (sq_steps(steps), sq_steps(plain))
