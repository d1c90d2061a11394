"""Does planning over the recorded frames help the shipped policy? Measured, not assumed.

    python benchmarks/graph_planning.py [--policy data/select/policy] [--lookahead 6 12]
        [--replay 1.5 4] [--goals N] [--out benchmarks/results/planning.md]

Run from a repository root after `dvc repro` (data/ with simulator shards, their embeddings
and the selected artifact); params.yaml gives the world and the evaluation's episodes, the
same the evaluate stage runs. Poses measure the graph, never build it.

The graph (search on the replay buffer, Eysenbach et al. 2019), from the artifact's own
distance embedding phi (in which one recorded step is one unit: the median distance of
consecutive frames): every dataset frame a node; each frame's --neighbours nearest frames in
phi within --radius units as two-way edges of their phi distance plus --hop-cost; each
recorded step a one-way edge of 1. The goal's distance to every node: Dijkstra from the five
frames nearest the goal image in phi (plus their phi distance to it).

Policies on the evaluation's episodes, against the artifact as shipped:
- subgoal L: the artifact conditioned, every step, on the frame within L units of the current
  one (in phi) with the least graph distance to the goal; the goal itself when it lies
  within L units;
- replay L: no learned policy; the recorded action of the frame, within L units of the
  current one, whose recorded successor has the least graph distance to the goal.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402

GOAL_NODES = 5  # frames nearest the goal image that anchor its graph distances
PROBE_SOURCES, PROBE_TARGETS = 30, 300  # frame pairs for the graph's Spearman against geodesic distance


class FrameGraph:
    """Nodes: the dataset frames embedded by phi [N, k] (in step units); edges as the module says."""

    def __init__(self, z: torch.Tensor, ep_end: torch.Tensor, neighbours: int, radius: float, hop_cost: float):
        from minav_core.relabel import transition_starts

        n = z.shape[0]
        idx = np.arange(n)
        steps = transition_starts(ep_end).numpy()  # frames with a recorded successor
        self.has_next = np.isin(idx, steps)
        self.unit = float((z[steps] - z[steps + 1]).norm(dim=1).median())
        self.z = z / self.unit
        d = torch.cdist(self.z, self.z)
        d.fill_diagonal_(float("inf"))
        near, nn = (x.numpy() for x in d.topk(neighbours, largest=False))
        keep = (near <= radius).ravel()
        a, b, w = np.repeat(idx, neighbours)[keep], nn.ravel()[keep], near.ravel()[keep] + hop_cost
        self.edge_pairs = (a, b)
        graph = csr_matrix((np.concatenate([w, w, np.ones(len(steps))]),
                            (np.concatenate([a, b, steps]), np.concatenate([b, a, steps + 1]))), shape=(n, n))
        graph.sum_duplicates()
        self.graph, self.reverse = graph, graph.T.tocsr()
        self._to_goal: dict[bytes, np.ndarray] = {}

    def distances(self, zq: torch.Tensor) -> np.ndarray:
        """phi distance [N] (units) of one embedded frame (already divided by the unit) to every node."""
        return (self.z - zq).norm(dim=1).numpy()

    def to_goal(self, zg: torch.Tensor) -> np.ndarray:
        """Graph distance [N] of every node to the goal (cached per goal)."""
        key = zg.numpy().tobytes()
        if key not in self._to_goal:
            d = self.distances(zg)
            anchors = np.argsort(d)[:GOAL_NODES]
            self._to_goal[key] = (dijkstra(self.reverse, indices=anchors) + d[anchors, None]).min(axis=0)
        return self._to_goal[key]


def graph_quality(graph: FrameGraph, pose: np.ndarray, world) -> dict:
    a, b = graph.edge_pairs
    apart = np.linalg.norm(pose[a, :2] - pose[b, :2], axis=1)
    rng = np.random.default_rng(0)
    src = rng.choice(len(pose), PROBE_SOURCES, replace=False)
    tgt = rng.choice(len(pose), PROBE_TARGETS, replace=False)
    along = dijkstra(graph.graph, indices=src)[:, tgt].ravel()
    straight = np.concatenate([graph.distances(graph.z[s])[tgt] for s in src])
    geodesic = np.concatenate([world.shortest_path_length(np.broadcast_to(pose[s, :2], (len(tgt), 2)), pose[tgt, :2])
                               for s in src])
    ok = np.isfinite(along) & np.isfinite(geodesic)
    return {"edges": len(a), "beyond_2m": float(np.mean(apart > 2.0)),
            "rho_graph": float(spearmanr(along[ok], geodesic[ok])[0]),
            "rho_straight": float(spearmanr(straight[ok], geodesic[ok])[0])}


@torch.no_grad()
def embedded(graph: FrameGraph, phi, stack: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The current frames (the newest of each stack) and the goals in phi, in step units."""
    return phi(stack[:, -1].float()) / graph.unit, phi(goal.float()) / graph.unit


def subgoal_policy(graph: FrameGraph, phi, feat: torch.Tensor, act, lookahead: float):
    """act(stack, goal) with the goal replaced by the best frame within `lookahead` units."""
    def plan(stack: torch.Tensor, goal: torch.Tensor) -> np.ndarray:
        zc, zg = embedded(graph, phi, stack, goal)
        sub = goal.clone()
        for i in range(len(goal)):
            near = np.flatnonzero(graph.distances(zc[i]) <= lookahead)
            if float((zc[i] - zg[i]).norm()) > lookahead and len(near):
                sub[i] = feat[near[np.argmin(graph.to_goal(zg[i])[near])]]
        return act(stack, sub)
    return plan


def replay_policy(graph: FrameGraph, phi, actions: np.ndarray, lookahead: float):
    """The recorded action of the nearby frame whose successor is closest to the goal."""
    def plan(stack: torch.Tensor, goal: torch.Tensor) -> np.ndarray:
        zc, zg = embedded(graph, phi, stack, goal)
        out = np.empty((len(goal), 3), np.float32)
        for i in range(len(goal)):
            dc = np.where(graph.has_next, graph.distances(zc[i]), np.inf)
            near = np.flatnonzero(dc <= lookahead)
            near = near if len(near) else np.argsort(dc)[:GOAL_NODES]
            out[i] = actions[near[np.argmin(dc[near] + 1 + graph.to_goal(zg[i])[near + 1])]]
        return out
    return plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--policy", type=Path, default=Path("data/select/policy"))
    ap.add_argument("--neighbours", type=int, default=10)
    ap.add_argument("--radius", type=float, default=3.0, help="longest neighbour edge, step units")
    ap.add_argument("--hop-cost", type=float, default=0.5, help="added to every neighbour edge, step units")
    ap.add_argument("--lookahead", type=float, nargs="*", default=[6.0, 12.0])
    ap.add_argument("--replay", type=float, nargs="*", default=[1.5, 4.0])
    ap.add_argument("--goals", type=int, default=None, help="evaluation goals (default evaluate.goals)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/planning.md"))
    args = ap.parse_args()
    torch.set_num_threads(1)

    from minav_core.config import load_params
    from minav_core.dataset import load_offline_data
    from minav_core.evaluate import EvalPolicy, Evaluator, Proxy, checkpoint_policy, summarize

    params = load_params(args.params)
    if args.goals:
        params = params.model_copy(update={"evaluate": params.evaluate.model_copy(update={"goals": args.goals})})
    data = load_offline_data(params)
    evaluator = Evaluator(params)
    runtime = evaluator.runtime(args.policy)
    phi = runtime.policy.actor.embedding if hasattr(runtime.policy, "actor") else runtime.policy.embedding
    if phi is None:
        raise SystemExit(f"{args.policy}: the artifact carries no distance embedding to plan in")
    feat = data.feat.float()
    with torch.no_grad():
        graph = FrameGraph(phi(feat), data.ep_end, args.neighbours, args.radius, args.hop_cost)
    quality = graph_quality(graph, data.pose.numpy(), evaluator.world)
    shipped = checkpoint_policy(runtime, "shipped")
    proxy = Proxy(shipped.features, runtime.success_threshold, runtime.similarity_frames)
    runs = [("the artifact as shipped", runtime.act)]
    runs += [(f"subgoal, lookahead {L:g}", subgoal_policy(graph, phi, feat, runtime.act, L)) for L in args.lookahead]
    runs += [(f"replay of recorded actions, lookahead {L:g}", replay_policy(graph, phi, data.actions.numpy(), L))
             for L in args.replay]
    rows = []
    for name, act in runs:
        if hasattr(runtime.policy, "reset_generator"):
            runtime.policy.reset_generator()  # every run draws the same candidate stream
        s = summarize(evaluator.run(EvalPolicy(name, act, shipped.features, shipped.history), proxy).episodes)
        rows.append(f"| {name} | {s['success_rate']:.1%} | {s['stl']:.1%} | {s['episodes']} |")
        print(rows[-1], flush=True)
    text = "\n".join([
        "# Planning over the recorded frames (benchmarks/graph_planning.py)", "",
        f"Machine: {describe_machine()}. World `{params.world.name}`, artifact `{args.policy}`, "
        f"{len(feat)} frames; {quality['edges']} neighbour edges ({args.neighbours} nearest within "
        f"{args.radius:g} steps), {quality['beyond_2m']:.1%} of them joining frames over 2 m apart; Spearman "
        f"against the geodesic distance: graph {quality['rho_graph']:.2f}, straight phi distance "
        f"{quality['rho_straight']:.2f}.", "",
        "| policy | SR | STL | episodes |", "|---|---|---|---|", *rows, ""])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
