"""``lerp theory``: run the theory lab and write theory/report.md, report.json and PNG figures."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from lerp.io import write_json  # noqa: E402
from lerp.theory.lab import (  # noqa: E402
    TabularConfig,
    gridworld,
    lemma2_frequencies,
    lemma3,
    random_mdp,
    softmax_policy,
    tabular_method,
    total_variation,
    value_iteration,
)


def run_theory(out: Path, seeds: int = 20, seed: int = 0, n_reward_samples: int = 300) -> dict[str, Any]:
    """All experiments; returns report.json's content."""
    start = time.time()
    torch.set_num_threads(1)  # tiny tensors: threads only add overhead
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    mdps = [random_mdp(10, 3, np.random.default_rng(seed + 1)), random_mdp(30, 4, np.random.default_rng(seed + 2)),
            gridworld(5)]
    report: dict[str, Any] = {"seed": seed}

    # Lemma 2 -------------------------------------------------------------------------------------------
    mdp = mdps[0]
    Q, _ = value_iteration(mdp)
    l2: dict[str, Any] = {"mdp": mdp.name, "gamma": mdp.gamma, "sampling": [], "by_beta": []}
    beta = 0.05
    target = softmax_policy(Q, (1 - mdp.gamma) / beta)
    for n in (100, 1000, 10000, 100000):
        freq = lemma2_frequencies(mdp, beta, n, rng, mode="q")
        l2["sampling"].append({"samples": n, "tv": total_variation(freq, target)})
    for b in (0.01, 0.03, 0.1, 0.3, 1.0, 3.0):
        target_b = softmax_policy(Q, (1 - mdp.gamma) / b)
        fq = lemma2_frequencies(mdp, b, 4000, rng, mode="q")
        fr = lemma2_frequencies(mdp, b, n_reward_samples, rng, mode="reward")
        l2["by_beta"].append({"beta": b, "tv_q_noise": total_variation(fq, target_b),
                              "tv_reward_noise": total_variation(fr, target_b),
                              "tv_reward_noise_lambda_1_over_beta": total_variation(fr, softmax_policy(Q, 1 / b)),
                              "tv_uniform": total_variation(np.full_like(target_b, 1 / mdp.n_actions), target_b)})
    fig_state = int(np.argmax(np.ptp(Q, 1)))
    freq = lemma2_frequencies(mdp, 0.1, 20000, rng, mode="q")
    freq_r = lemma2_frequencies(mdp, 0.1, n_reward_samples, rng, mode="reward")
    sm = softmax_policy(Q, (1 - mdp.gamma) / 0.1)
    report["lemma2"] = l2

    # Lemma 3 / Corollary 1 -----------------------------------------------------------------------------
    betas = np.array([0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0])
    etas = np.array([0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9])
    report["lemma3"] = []
    l3_all = []
    for m in mdps:
        res = lemma3(m, betas, etas)
        l3_all.append((m, res))
        report["lemma3"].append({"mdp": m.name, "beta_fits": res["beta_fits"], "eta_fits": res["eta_fits"]})

    # The method on tabular MDPs --------------------------------------------------------------------------
    cfg = TabularConfig()
    runs = []
    for k in range(seeds):
        m = random_mdp(20, 4, np.random.default_rng(1000 + k))
        runs.append(tabular_method(m, cfg, seed=k))
    method: dict[str, Any] = {"mdps": seeds, "mdp": "random-20x4", "config": {
        k: v for k, v in cfg.__dict__.items()}, "objectives": {}}
    for obj in runs[0]["objectives"]:
        rows = [r["objectives"][obj] for r in runs]
        method["objectives"][obj] = {
            "bd_rate": float(np.mean([r["beats_demonstrator"] for r in rows])),
            "reward_corr_mean": float(np.nanmean([r["reward_corr"] for r in rows])),
            "reward_corr_std": float(np.nanstd([r["reward_corr"] for r in rows])),
            "normalised_value_mean": float(np.mean([
                (r["value"] - run["value"]["uniform"]) / (run["value"]["optimal"] - run["value"]["uniform"])
                for r, run in zip(rows, runs, strict=True)]))}
    method["demonstrator_normalised_value"] = float(np.mean([
        (r["value"]["demonstrator"] - r["value"]["uniform"]) / (r["value"]["optimal"] - r["value"]["uniform"])
        for r in runs]))
    method["bc_normalised_value"] = float(np.mean([
        (r["value"]["bc"] - r["value"]["uniform"]) / (r["value"]["optimal"] - r["value"]["uniform"]) for r in runs]))
    report["method"] = method
    report["seconds"] = round(time.time() - start, 1)

    _figures(out, report, mdp, fig_state, freq, freq_r, sm, l3_all)
    write_json(out / "report.json", report)
    (out / "report.md").write_text(_markdown(report))
    return report


def _figures(out: Path, report: dict[str, Any], mdp: Any, s: int, freq: np.ndarray, freq_r: np.ndarray,
             sm: np.ndarray, l3_all: list[Any]) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(mdp.n_actions)
    axes[0].bar(x - 0.27, sm[s], 0.27, label="softmax(lambda Q*) (eq. 6)")
    axes[0].bar(x, freq[s], 0.27, label="Gumbel on Q (Lemma 1 exact)")
    axes[0].bar(x + 0.27, freq_r[s], 0.27, label="Gumbel on the reward")
    axes[0].set_xlabel(f"action (state {s}, beta = 0.1)")
    axes[0].set_ylabel("probability")
    axes[0].legend(fontsize=7)
    by = report["lemma2"]["by_beta"]
    axes[1].loglog([b["beta"] for b in by], [b["tv_q_noise"] for b in by], "o-", label="Gumbel on Q")
    axes[1].loglog([b["beta"] for b in by], [b["tv_reward_noise"] for b in by], "s-", label="Gumbel on the reward")
    axes[1].set_xlabel("beta")
    axes[1].set_ylabel("mean TV distance to softmax")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "lemma2.png", dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(2, len(l3_all), figsize=(4 * len(l3_all), 7))
    for col, (m, res) in enumerate(l3_all):
        for row, (key, fits, xs_of) in enumerate([
            ("beta_gaps", res["beta_fits"], {"sqrt": lambda g: np.sqrt(g["i"] - g["j"]),
                                             "linear": lambda g: g["i"] - g["j"]}),
            ("eta_gaps", res["eta_fits"], {"sqrt_log": lambda g: np.sqrt(np.log(g["i"]) - np.log(g["j"])),
                                           "linear": lambda g: g["i"] - g["j"]})]):
            ax = axes[row, col]
            gaps = res[key]
            y = np.array([g["gap"] for g in gaps])
            first = next(iter(xs_of))
            x1 = np.array([xs_of[first](g) for g in gaps])
            ax.scatter(x1, y, s=10, label=f"{first}: R2 {fits[first]['r2']:.3f}")
            order = np.argsort(x1)
            ax.plot(x1[order], fits[first]["c"] * x1[order], "k-", lw=1)
            xl = np.array([xs_of["linear"](g) for g in gaps])
            ax.scatter(x1, fits["linear"]["c"] * xl, s=6, marker="x",
                       label=f"linear fit: R2 {fits['linear']['r2']:.3f}")
            ax.set_title(f"{m.name}: {'beta' if row == 0 else 'eta'}", fontsize=9)
            ax.set_xlabel("sqrt(beta_i - beta_j)" if row == 0 else "sqrt(log eta_i - log eta_j)")
            ax.set_ylabel("sup_s V_j - V_i")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "lemma3.png", dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    objs = list(report["method"]["objectives"])
    vals = report["method"]["objectives"]
    axes[0].bar(objs, [vals[o]["bd_rate"] for o in objs])
    axes[0].set_ylabel("fraction of MDPs beating the demonstrator")
    axes[0].set_ylim(0, 1)
    axes[1].bar(objs, [vals[o]["reward_corr_mean"] for o in objs], yerr=[vals[o]["reward_corr_std"] for o in objs])
    axes[1].set_ylabel("corr(learned r, true r)")
    fig.tight_layout()
    fig.savefig(out / "method.png", dpi=100)
    plt.close(fig)


def _markdown(r: dict[str, Any]) -> str:
    l2 = r["lemma2"]
    lines = ["# Theory lab", "", f"Finished in {r['seconds']} s. Figures: `lemma2.png`, `lemma3.png`, `method.png`.",
             "", "## Verdicts", ""] + [f"- {v}" for v in _verdicts(r)] + [
             "", "## Lemma 2: Gumbel noise gives a softmax demonstrator", "",
             f"MDP {l2['mdp']}, gamma {l2['gamma']}. Noise on Q (Lemma 1 taken as exact), beta = 0.05: mean total "
             "variation distance between the greedy demonstrator's empirical action frequencies and "
             "softmax(lambda Q*), lambda = (1 - gamma) / beta:", "", "| samples | TV |", "|---|---|"]
    lines += [f"| {s['samples']} | {s['tv']:.4f} |" for s in l2["sampling"]]
    lines += ["", "The distance shrinks like 1/sqrt(samples): with noise on Q the lemma is exact (the Gumbel-max "
              "trick).", "", "Noise on the reward itself (the setting of Lemma 1: r~ = r + beta eps, the noisy MDP "
              "solved exactly), against the softmax of eq. (6) with lambda = (1 - gamma)/beta and, beside it, "
              "with lambda = 1/beta (the immediate reward noise alone):", "",
              "| beta | TV (noise on Q) | TV (noise on reward) | TV (noise on reward, lambda = 1/beta) | "
              "TV of uniform |", "|---|---|---|---|---|"]
    lines += [f"| {b['beta']} | {b['tv_q_noise']:.3f} | {b['tv_reward_noise']:.3f} | "
              f"{b['tv_reward_noise_lambda_1_over_beta']:.3f} | {b['tv_uniform']:.3f} |" for b in l2["by_beta"]]
    worst = max(l2["by_beta"], key=lambda b: b["tv_reward_noise"] - b["tv_q_noise"])
    lines += ["", f"With the noise on the reward the softmax of eq. (6) is only an approximation: the gap to it "
              f"is largest at beta = {worst['beta']} (TV {worst['tv_reward_noise']:.3f} against "
              f"{worst['tv_q_noise']:.3f}). Lemma 1 replaces the discounted sum of future noise by one Gumbel "
              "term of scale beta/(1 - gamma); the sum of Gumbels is not Gumbel, and the noisy future values "
              "enter through a max, so the approximation fails once beta is comparable with the gaps in Q*. "
              "Where the lambda = 1/beta column is smaller, the noisy-reward demonstrator is greedier than "
              "Lemma 2 predicts: future noise is averaged by the transition expectation instead of adding up "
              "to a Gumbel of scale beta/(1 - gamma). "
              "Note also that Gumbel(0, beta) has mean 0.577 beta, not 0 as the paper's zero-mean assumption "
              "says; a constant shift does not change the greedy action.", "",
              "## Lemma 3 and Corollary 1: value gap against noise difference", "",
              "Fits y = c x through the origin of the exact sup_s V^{pi_j}(s) - V^{pi_i}(s) over all pairs "
              "i > j (R^2; higher is better):", "",
              "| MDP | beta: sqrt | beta: linear | beta <= 0.2: sqrt | beta <= 0.2: linear | eta: sqrt(log) | "
              "eta: linear | eta: sqrt(linear) | eta <= 0.3: sqrt(log) | eta <= 0.3: linear |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for row in r["lemma3"]:
        bf, ef = row["beta_fits"], row["eta_fits"]
        lines.append(f"| {row['mdp']} | {bf['sqrt']['r2']:.3f} | {bf['linear']['r2']:.3f} | "
                     f"{bf['sqrt_small']['r2']:.3f} | {bf['linear_small']['r2']:.3f} | "
                     f"{ef['sqrt_log']['r2']:.3f} | {ef['linear']['r2']:.3f} | {ef['sqrt_linear']['r2']:.3f} | "
                     f"{ef['sqrt_log_small']['r2']:.3f} | {ef['linear_small']['r2']:.3f} |")
    lines += ["", "An R^2 below 0 means the proportional fit is worse than a constant: over the wide beta grid the "
              "gap saturates (both policies approach uniform), which no proportionality captures."]
    lines += ["", _lemma3_verdict(r["lemma3"]), "", "## The method on tabular MDPs", ""]
    m = r["method"]
    lines += [f"{m['mdps']} random MDPs ({m['mdp']}): a Lemma-2 demonstrator (beta = {m['config']['demo_beta']}) "
              f"-> {m['config']['n_demos']} demonstrations -> tabular BC -> eps-greedy levels -> "
              f"{m['config']['n_pairs']} ranked pairs -> a reward table trained with `lerp.preference_loss` -> "
              "the optimal policy of the learned reward, valued exactly on the true reward. ME-IRL: the reward "
              "fitted to the same demonstrations alone by exact maximum-entropy IRL (soft value iteration, "
              "`lerp.theory.maxent`), no noise and no pairs.", "",
              f"Normalised value (0 = uniform policy, 1 = optimal): demonstrator "
              f"{m['demonstrator_normalised_value']:.3f}, BC {m['bc_normalised_value']:.3f}.", "",
              "| objective | beats the demonstrator (fraction of MDPs) | normalised value | corr(learned r, true r) |",
              "|---|---|---|---|"]
    for obj, v in m["objectives"].items():
        lines.append(f"| {obj} | {v['bd_rate']:.2f} | {v['normalised_value_mean']:.3f} | "
                     f"{v['reward_corr_mean']:.3f} +- {v['reward_corr_std']:.3f} |")
    return "\n".join(lines) + "\n"


def _verdicts(r: dict[str, Any]) -> list[str]:
    """One line per statement of the paper: does it hold here, with the number that says so."""
    l2 = r["lemma2"]
    last = l2["sampling"][-1]
    worst = max(b["tv_reward_noise"] for b in l2["by_beta"])
    out = [f"Lemma 2 holds exactly when the Gumbel noise is added to Q* (Lemma 1 taken as exact): the TV distance "
           f"to softmax(lambda Q*) falls to {last['tv']:.4f} with {last['samples']} samples.",
           f"With the noise on the reward, as the lemma's premise says, the demonstrator is not that softmax: TV up "
           f"to {worst:.3f}; a softmax with lambda = 1/beta (immediate noise only) fits better for small beta. "
           "Lemma 1's beta/(1 - gamma) scaling is the approximation that breaks."]
    rows = r["lemma3"]
    sq = [row["beta_fits"]["sqrt"]["r2"] for row in rows]
    sq_small = [row["beta_fits"]["sqrt_small"]["r2"] for row in rows]
    out.append(f"Lemma 3 (gap proportional to sqrt(beta_i - beta_j)) is not borne out: R^2 of the proportional fit "
               f"{min(sq):.2f}..{max(sq):.2f} over all pairs and {min(sq_small):.2f}..{max(sq_small):.2f} "
               "for beta <= 0.2, though sqrt fits better than linear in the small-noise regime.")
    lg = [row["eta_fits"]["sqrt_log"]["r2"] for row in rows]
    lin = [row["eta_fits"]["linear"]["r2"] for row in rows]
    out.append(f"Corollary 1 (gap proportional to sqrt(log eta_i - log eta_j)) does not hold for eps-greedy noise: "
               f"R^2 {min(lg):.2f}..{max(lg):.2f}, against {min(lin):.3f}..{max(lin):.3f} for the linear "
               "|eta_i - eta_j| (the value of an eps-greedy mixture is close to linear in eta).")
    m = r["method"]["objectives"]
    best = max(m, key=lambda o: m[o]["bd_rate"])
    out.append("The whole method beats the demonstrator on " + ", ".join(
        f"{o} {v['bd_rate']:.0%}" for o, v in m.items()) + f" of {r['method']['mdps']} MDPs; "
        f"{best} does best here; LERP against D-REX: normalised value {m['lerp']['normalised_value_mean']:.3f} vs "
        f"{m['drex']['normalised_value_mean']:.3f}, reward correlation {m['lerp']['reward_corr_mean']:.3f} vs "
        f"{m['drex']['reward_corr_mean']:.3f}.")
    return out


def _lemma3_verdict(rows: list[dict[str, Any]]) -> str:
    sqrt_wins = sum(1 for r in rows if r["beta_fits"]["sqrt_small"]["r2"] > r["beta_fits"]["linear_small"]["r2"])
    log_wins = sum(1 for r in rows if r["eta_fits"]["sqrt_log"]["r2"] > r["eta_fits"]["linear"]["r2"])
    return (f"For small noise (beta <= 0.2), sqrt(beta_i - beta_j) fits the gap better than the linear alternative "
            f"on {sqrt_wins} of {len(rows)} "
            f"MDPs; sqrt(log eta_i - log eta_j) beats the linear |eta_i - eta_j| on {log_wins} of {len(rows)}. "
            "Lemma 3 and Corollary 1 state upper-bound proportionalities; where the fit is poor the bound is "
            "loose rather than wrong, but the weight LERP derives from it is then not the shape of the real gap.")
