"""The pbatoolkit side of the peer benchmark (see run.sh).

Reads the problem that `examples/peer_problem.rs write DIR` wrote and

- `check DIR`: shows that pbatoolkit's energy, set up as below, is handsim's
  energy: energy, gradient and Hessian-vector products at handsim's check
  configuration (exits 1 if they differ by more than 1e-9 relative);
- `solve DIR ROUND`: solves it from rest with the same Newton method as
  handsim's `NewtonSolver` (below), pbatoolkit assembling energy, gradient and
  Hessian, CHOLMOD factorizing; writes pbat_x.npy and pbat_round_ROUND.json;
- `report DIR`: the table of both solvers' rounds.

The mapping (checked by `check`). handsim's tet energy is
    W psi(F_e),  F_e = Ds Dm^-1 Fp^-1,  W = V det Fp,
    psi(F) = mu/2 (|F|^2 - 3) + lambda'/2 (det F - alpha)^2 - mu^2/(2 lambda'),
    lambda' = lambda + mu,  alpha = 1 + mu/lambda'.
pbatoolkit 0.0.11's StableNeoHookean is mu/2 (|F|^2 - 3) + l/2 (det F - 1 - mu/l)^2
(Smith et al. 2018 without the constant), so it is handsim's psi with
l = lambda + mu (not lambda), up to the constant mu^2/(2 lambda') that only
shifts the energy. pbatoolkit takes the per-element shape-function gradients
GNe (4x3, F = X_e GNe) and quadrature weights as arguments, so the plastic
strain goes in through them: GNe' = GNe Fp^-1 (the rest shape Dm' = Fp Dm),
w' = V det Fp. The springs k/2 |x_v - t_v|^2 of the pinned vertices are added
in numpy (k on the diagonal).
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sps
from sksparse.cholmod import CholmodNotPositiveDefiniteError, analyze

import pbatoolkit as pbat

fem = pbat.pbat.fem
FLAGS_ALL = int(fem.ElementElasticityComputationFlags.Potential) | int(
    fem.ElementElasticityComputationFlags.Gradient
) | int(fem.ElementElasticityComputationFlags.Hessian)
FLAGS_ENERGY = int(fem.ElementElasticityComputationFlags.Potential)


class Problem:
    """The problem of DIR in pbatoolkit's terms."""

    def __init__(self, folder):
        d = Path(folder)
        self.info = json.loads((d / "problem.json").read_text())
        X = np.load(d / "rest_vertices.npy")  # (n, 3)
        T = np.load(d / "tets.npy").astype(np.int64)  # (m, 4)
        Fp = np.load(d / "plastic_strains.npy")  # (m, 3, 3)
        self.pinned = np.load(d / "pinned.npy").astype(np.int64)
        self.targets = np.load(d / "pinned_targets.npy")
        self.X = X
        self.n = X.shape[0]
        self.m = T.shape[0]
        self.E = np.asfortranarray(T.T)  # (4, m)
        mu, lam = self.info["mu_pa"], self.info["lambda_pa"]
        self.mu, self.lam = mu, lam
        self.k = self.info["spring_stiffness_n_per_m"]
        self.f_ref = self.info["force_scale_n"]
        # rest volumes and pbatoolkit's own shape-function gradients of the rest mesh
        Dm = np.stack([X[T[:, a]] - X[T[:, 0]] for a in (1, 2, 3)], axis=2)  # (m, 3, 3) columns
        V = np.linalg.det(Dm) / 6.0
        self.V = V
        GN = fem.shape_function_gradients(
            self.E, np.asfortranarray(X.T), element=fem.Element.Tetrahedron, order=1, dims=3, quadrature_order=1
        )  # (4, 3m)
        GN = GN.reshape(4, self.m, 3).transpose(1, 0, 2)  # (m, 4, 3)
        # the same from Dm^-1: rows [-1^T B; B], B = Dm^-1
        B = np.linalg.inv(Dm)
        beta = np.concatenate([-B.sum(axis=1, keepdims=True), B], axis=1)
        self.gn_mismatch = float(np.abs(GN - beta).max() / np.abs(beta).max())
        Fp_inv = np.linalg.inv(Fp)
        GNp = GN @ Fp_inv  # (m, 4, 3)
        self.GNeg = np.asfortranarray(GNp.transpose(1, 0, 2).reshape(4, 3 * self.m))
        self.wg = V * np.linalg.det(Fp)
        self.eg = np.arange(self.m, dtype=np.int64)
        self.mug = np.full(self.m, mu)
        self.lambdag = np.full(self.m, lam + mu)  # pbatoolkit's lambda is handsim's lambda'
        self.constant = float(np.sum(self.wg) * mu * mu / (2.0 * (lam + mu)))
        self.pinned_dofs = (3 * self.pinned[:, None] + np.arange(3)[None, :]).ravel()
        self.target_flat = self.targets.ravel()
        self._diag_pos = None
        self._pattern = None

    def _pbat(self, x, flags, correction):
        return fem.hyper_elastic_potential(
            self.E,
            self.n,
            eg=self.eg,
            wg=self.wg,
            GNeg=self.GNeg,
            mug=self.mug,
            lambdag=self.lambdag,
            x=x,
            energy=fem.HyperElasticEnergy.StableNeoHookean,
            flags=flags,
            spd_correction=correction,
            element=fem.Element.Tetrahedron,
            order=1,
            dims=3,
        )

    def elastic(self, x, project):
        """Elastic energy (handsim's constant included), gradient, Hessian (CSR, full)."""
        corr = fem.HyperElasticSpdCorrection.Projection if project else fem.HyperElasticSpdCorrection.NoCorrection
        U, g, H = self._pbat(x, FLAGS_ALL, corr)
        return U - self.constant, g, H

    def spring_energy(self, x):
        r = x[self.pinned_dofs] - self.target_flat
        return 0.5 * self.k * float(r @ r)

    def energy(self, x):
        U, _, _ = self._pbat(x, FLAGS_ENERGY, fem.HyperElasticSpdCorrection.NoCorrection)
        return U - self.constant + self.spring_energy(x)

    def assemble(self, x, project):
        """Total energy, gradient and Hessian (CSC; symmetric, so CSR's arrays)."""
        e, g, H = self.elastic(x, project)
        g = np.array(g, copy=True)
        g[self.pinned_dofs] += self.k * (x[self.pinned_dofs] - self.target_flat)
        if self._pattern is None:
            self._pattern = (H.indptr.copy(), H.indices.copy())
            rows = np.repeat(np.arange(H.shape[0]), np.diff(H.indptr))
            self.diagonal = np.flatnonzero(H.indices == rows)  # position of each diagonal entry in H.data
            if self.diagonal.shape[0] != H.shape[0]:
                raise RuntimeError("pbatoolkit's Hessian does not store every diagonal entry")
            self._diag_pos = self.diagonal[self.pinned_dofs]
        elif H.indptr.shape != self._pattern[0].shape or H.indices.shape != self._pattern[1].shape:
            raise RuntimeError("pbatoolkit returned a Hessian with another pattern")
        data = H.data
        data[self._diag_pos] += self.k
        Hc = sps.csc_matrix((data, H.indices, H.indptr), shape=H.shape)
        return e + self.spring_energy(x), g, Hc


def check(folder):
    d = Path(folder)
    p = Problem(folder)
    x = np.load(d / "check_x.npy").ravel()
    ref = json.loads((d / "check.json").read_text())
    g_ref = np.load(d / "check_grad.npy").ravel()
    v = np.load(d / "check_v.npy")
    rows = []
    e, g, H = p.elastic(x, project=False)
    _, _, Hp = p.elastic(x, project=True)
    e_ref = ref["elastic_energy_j"]
    rows.append(("shape-function gradients vs Dm^-1 (relative, max)", p.gn_mismatch, True))
    rows.append(("elastic energy (relative)", abs(e - e_ref) / abs(e_ref), True))
    rows.append(("elastic energy without handsim's constant (relative)", abs(e + p.constant - e_ref) / abs(e_ref), False))
    rows.append(("gradient (max abs diff / max abs)", np.abs(g - g_ref).max() / np.abs(g_ref).max(), True))
    for name, M, f, strict in [
        ("exact Hessian times v", H, "check_hv_exact.npy", True),
        ("projected Hessian times v", Hp, "check_hv_projected.npy", True),
    ]:
        hv_ref = np.load(d / f)
        rows.append((name + " (max abs diff / max abs)", np.abs(M @ v - hv_ref).max() / np.abs(hv_ref).max(), strict))
    # with lambda instead of lambda + mu (the easy mistake)
    saved = p.lambdag
    p.lambdag = np.full(p.m, p.lam)
    U, g_wrong, _ = p._pbat(x, FLAGS_ALL, fem.HyperElasticSpdCorrection.NoCorrection)
    p.lambdag = saved
    rows.append(("gradient with pbatoolkit lambda = lambda (the wrong mapping)", np.abs(g_wrong - g_ref).max() / np.abs(g_ref).max(), False))
    print(f"check at handsim's check configuration ({ref['inverted_tets']} inverted tets), elastic energy {e_ref:.9e} J:")
    ok = True
    for name, val, strict in rows:
        flag = "" if not strict else ("  ok" if val < 1e-9 else "  MISMATCH")
        ok &= (not strict) or val < 1e-9
        print(f"  {name}: {val:.2e}{flag}")
    return 0 if ok else 1


class Settings:
    """handsim's NewtonSettings defaults (src/solver/newton.rs)."""

    armijo = 1e-4
    backtrack = 0.5
    max_backtracks = 30
    exact_hessian_below = 1e-2
    exact_hessian_retry = 0.1
    stall_damping = 1e-3
    max_iterations = 200


MAX_SHIFT_RETRIES = 12


class Cholesky:
    """CHOLMOD: symbolic analysis once, numeric factorization per step."""

    def __init__(self, H):
        t = time.perf_counter()
        self.factor = analyze(H)
        self.analyze_s = time.perf_counter() - t

    def factorize(self, H):
        """False when H is not positive definite."""
        try:
            self.factor.cholesky_inplace(H)
            return True
        except CholmodNotPositiveDefiniteError:
            return False

    def solve(self, b):
        return self.factor(b)


def with_diagonal(H, diagonal, add):
    """H + diag(add) on H's own pattern (`diagonal`: positions of the diagonal in H.data)."""
    out = H.copy()
    out.data[diagonal] += add
    return out


def newton(p, x, tol, s=Settings):
    """handsim's NewtonSolver::run, step for step: projected Newton with Armijo
    backtracking; below residual 1e-2 the exact Hessian (back to projection
    when CHOLMOD finds it indefinite); when projected Newton stalls, the exact
    Hessian damped by delta diag(|H|)."""
    rep = dict(iterations=0, converged=False, history=[], exact_steps=0, rejections=0, damped_steps=0, shifts=0,
               stalls=0, non_descent=0, assembly_s=0.0, factorization_s=0.0, solve_s=0.0, line_search_s=0.0)
    exact_allowed = s.exact_hessian_below > 0
    exact_below = s.exact_hessian_below
    project = True
    damping = None

    def assemble(project):
        t = time.perf_counter()
        out = p.assemble(x, project)
        rep["assembly_s"] += time.perf_counter() - t
        return out

    t_start = time.perf_counter()
    energy, g, H = assemble(project)
    chol = Cholesky(H)
    rep["analyze_s"] = chol.analyze_s
    t_start += chol.analyze_s  # symbolic analysis is setup, as in handsim's NewtonSolver::new
    while True:
        r = float(np.abs(g).max()) / p.f_ref
        rep["history"].append(r)
        rep["residual"], rep["energy_j"] = r, energy
        if r <= tol:
            rep["converged"] = True
            break
        if rep["iterations"] >= s.max_iterations:
            break
        h = rep["history"]
        if damping is None and project and s.stall_damping > 0 and len(h) > 5 and h[-1] > 0.5 * h[-6]:
            damping = s.stall_damping
            project = False
            energy, g, H = assemble(project)
        t = time.perf_counter()
        if damping is not None:
            while not chol.factorize(with_diagonal(H, p.diagonal, damping * np.abs(H.data[p.diagonal]))):
                damping *= 10.0
                rep["shifts"] += 1
                if damping > 1.0:
                    break
            if damping > 1.0:
                damping = None
                project = True
                rep["factorization_s"] += time.perf_counter() - t
                energy, g, H = assemble(project)
                t = time.perf_counter()
            else:
                rep["damped_steps"] += 1
        elif not project and not chol.factorize(H):
            rep["factorization_s"] += time.perf_counter() - t
            rep["rejections"] += 1
            exact_below = min(exact_below, r) * s.exact_hessian_retry
            project = True
            energy, g, H = assemble(project)
            t = time.perf_counter()
        if damping is None and project:
            shift = 1e-10 * np.abs(H.data[p.diagonal]).max()
            ok, retries = chol.factorize(H), 0
            while not ok:  # as handsim's SparseCholesky::factorize
                rep["shifts"] += 1
                retries += 1
                if retries > MAX_SHIFT_RETRIES:
                    raise RuntimeError("the projected Hessian is not factorizable even with a shift")
                ok = chol.factorize(with_diagonal(H, p.diagonal, shift))
                shift *= 10.0
        elif damping is None:
            rep["exact_steps"] += 1
        rep["factorization_s"] += time.perf_counter() - t
        t = time.perf_counter()
        d = -chol.solve(g)
        rep["solve_s"] += time.perf_counter() - t
        slope = float(d @ g)
        if not np.isfinite(slope) or slope >= 0:
            rep["non_descent"] += 1
            kmax = max(np.abs(H.data[p.diagonal]).max(), np.finfo(float).tiny)
            d = -g / kmax
            slope = -float(g @ g) / kmax
        t = time.perf_counter()
        noise = 1e3 * np.finfo(float).eps * (abs(energy) + p.f_ref * 1e-3)
        alpha, accepted = 1.0, None
        for _ in range(s.max_backtracks + 1):
            trial = x + alpha * d
            if alpha == 1.0 and -slope <= noise:
                accepted = trial
                break
            e = p.energy(trial)
            if np.isfinite(e) and e <= energy + s.armijo * alpha * slope + noise:
                accepted = trial
                break
            alpha *= s.backtrack
        rep["line_search_s"] += time.perf_counter() - t
        rep["iterations"] += 1
        if accepted is None:
            rep["stalls"] += 1
            break
        x = accepted
        exact_backtracked = (not project) and alpha < 1.0
        project = not (exact_allowed and not exact_backtracked and r < exact_below)
        if damping is not None:
            damping = damping * 10.0 if alpha < 1.0 else max(damping / 3.0, 1e-8)
            project = False
        energy, g, H = assemble(project)
    rep["solve_total_s"] = time.perf_counter() - t_start
    return x, rep


def solve(folder, round_):
    d = Path(folder)
    t = time.perf_counter()
    p = Problem(folder)
    setup = time.perf_counter() - t
    x0 = p.X.ravel().copy()
    x, rep = newton(p, x0, p.info["tolerance"])
    rep["setup_s"] = setup + rep["analyze_s"]
    rep["per_iteration_s"] = rep["solve_total_s"] / max(rep["iterations"], 1)
    rep["round"] = round_
    rep["factor_nnz"] = int(analyze_nnz(p, x))
    # which BLAS CHOLMOD got (scipy's own, libscipy_openblas, is not the one CHOLMOD links)
    maps = {Path(l.split()[-1]) for l in open("/proc/self/maps") if "blas" in l and "scipy" not in l}
    rep["blas"] = sorted(f"{m.parent.name}/{m.name}" for m in maps)
    np.save(d / "pbat_x.npy", x.reshape(-1, 3))
    (d / f"pbat_round_{round_}.json").write_text(json.dumps(rep, indent=1))
    print(f"pbat round {round_}: {'converged' if rep['converged'] else 'NOT converged'} in {rep['iterations']} "
          f"iterations, residual {rep['residual']:.2e}, energy {rep['energy_j']:.6e} J, "
          f"{rep['solve_total_s'] * 1e3:.1f} ms (assembly {rep['assembly_s'] * 1e3:.1f}, factorization "
          f"{rep['factorization_s'] * 1e3:.1f}, solve {rep['solve_s'] * 1e3:.1f}, line search "
          f"{rep['line_search_s'] * 1e3:.1f}); exact {rep['exact_steps']}, damped {rep['damped_steps']}")


def analyze_nnz(p, x):
    """Nonzeros of CHOLMOD's factor (for the report; not timed)."""
    _, _, H = p.assemble(x, True)
    f = analyze(H)
    f.cholesky_inplace(H)
    L = f.L()
    return L.nnz


def report(folder):
    d = Path(folder)

    def rounds(tag):
        return [json.loads(f.read_text()) for f in sorted(d.glob(f"{tag}_round_*.json"))]

    check(folder)
    print()
    hs, pb = rounds("handsim"), rounds("pbat")
    med = lambda xs: float(np.median(xs))
    info = json.loads((d / "problem.json").read_text())
    xh = np.load(d / "handsim_x.npy")
    xp = np.load(d / "pbat_x.npy")
    diff_mm = float(np.linalg.norm(xh - xp, axis=1).max() * 1e3)
    disp_mm = float(np.linalg.norm(xh - np.load(d / "rest_vertices.npy"), axis=1).max() * 1e3)
    print(f"problem: {info['n_tets']} tets, {info['n_vertices']} vertices ({3 * info['n_vertices']} DOFs), "
          f"{info['n_pinned']} pinned on springs; tolerance {info['tolerance']:g} on max|g| / f_ref "
          f"(f_ref = {info['force_scale_n']:.4g} N); {len(hs)} handsim and {len(pb)} pbatoolkit rounds, alternating, medians; "
          f"handsim on {hs[0]['threads']} threads (factorization on 1), CHOLMOD with {', '.join(pb[0]['blas']) or '?'}")
    print()
    print("| | handsim | pbatoolkit 0.0.11 + CHOLMOD | ratio (pbatoolkit / handsim) |")
    print("|---|---|---|---|")
    rows = [
        ("per converged solve, s", med([r["solve_s"] for r in hs]), med([r["solve_total_s"] for r in pb]), "{:.3f}"),
        ("per Newton step, ms", 1e3 * med([r["per_iteration_s"] for r in hs]), 1e3 * med([r["per_iteration_s"] for r in pb]), "{:.0f}"),
        ("  assembly per step, ms", 1e3 * med([r["assembly_s"] / r["iterations"] for r in hs]),
         1e3 * med([r["assembly_s"] / r["iterations"] for r in pb]), "{:.0f}"),
        ("  factorization per step, ms", 1e3 * med([r["factorization_s"] / r["iterations"] for r in hs]),
         1e3 * med([r["factorization_s"] / r["iterations"] for r in pb]), "{:.0f}"),
        ("  triangular solves + line search per step, ms",
         1e3 * med([(r["triangular_solve_s"] + r["line_search_s"]) / r["iterations"] for r in hs]),
         1e3 * med([(r["solve_s"] + r["line_search_s"]) / r["iterations"] for r in pb]), "{:.0f}"),
    ]
    for name, a, b, fmt in rows:
        print(f"| {name} | {fmt.format(a)} | {fmt.format(b)} | {b / a:.1f}x |")
    its_h = sorted({r["iterations"] for r in hs})
    its_p = sorted({r["iterations"] for r in pb})
    per_round_h = " / ".join(f"{r['solve_s']:.2f}" for r in hs)
    per_round_p = " / ".join(f"{r['solve_total_s']:.2f}" for r in pb)
    print(f"| solve in each round, s | {per_round_h} | {per_round_p} | |")
    print(f"| Newton steps | {'/'.join(map(str, its_h))} | {'/'.join(map(str, its_p))} | |")
    print(f"| of which exact / damped | {hs[0]['exact_hessian_steps']} / {hs[0]['damped_steps']} | "
          f"{pb[0]['exact_steps']} / {pb[0]['damped_steps']} | |")
    print(f"| final residual | {hs[-1]['residual']:.1e} | {pb[-1]['residual']:.1e} | |")
    print(f"| factor nonzeros, M | {hs[0]['factor_nnz'] / 1e6:.2f} | {pb[0]['factor_nnz'] / 1e6:.2f} | |")
    print(f"| setup (pattern, symbolic analysis), s | {med([r['setup_s'] for r in hs]):.3f} | "
          f"{med([r['setup_s'] for r in pb]):.3f} | |")
    print()
    print(f"max vertex difference of the two solutions: {diff_mm:.2e} mm (largest displacement {disp_mm:.1f} mm)")
    ratio = med([r["solve_total_s"] for r in pb]) / med([r["solve_s"] for r in hs])
    print(f"handsim is {ratio:.1f}x faster per converged solve: the 10x target is {'met' if ratio >= 10 else 'NOT met'}")


def main(argv):
    if len(argv) >= 2 and argv[0] == "check":
        return check(argv[1])
    if len(argv) >= 3 and argv[0] == "solve":
        solve(argv[1], int(argv[2]))
        return 0
    if len(argv) >= 2 and argv[0] == "report":
        report(argv[1])
        return 0
    print(__doc__)
    print("usage: pbat_peer.py check DIR | solve DIR ROUND | report DIR")
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
