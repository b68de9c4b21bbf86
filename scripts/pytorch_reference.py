#!/usr/bin/env python3
"""Reference outputs of the anticipation and intention models, for the safetensors import test.

Writes, per case, `<case>.safetensors` (the weights, under PyTorch's module names) and `<case>.json` (the frames and
the reference outputs: the context (h, c) after the frames, the decoder's full distribution at every step of greedy
decoding, the K beams with their summed log-probabilities, and for the intention model the distribution after every
frame) into host-trainer/tests/fixtures/pytorch/. The Rust test `host-trainer/tests/interop.rs` imports each
safetensors file through `anticipate`'s importer and compares what predictor-core computes with these values.

Two back ends compute the same model from the same weights:

* `--backend torch` builds it from `torch.nn.Linear` and `torch.nn.LSTMCell` (or a one-layer `torch.nn.LSTM`), in
  float32, as a PyTorch user would. Needs `pip install torch numpy safetensors`.
* `--backend numpy` (what the committed fixtures were made with) is an independent float64 implementation of the
  same equations with numpy: the exact values up to float64 rounding, so the test measures the core's float32 error
  itself. Needs `pip install numpy safetensors`.

Neither runs in CI: the fixtures are committed. Run from the repository root:

    python3 scripts/pytorch_reference.py --backend numpy
    python3 scripts/pytorch_reference.py --backend torch --out /tmp/torch-fixtures   # compare with the committed ones

The model (predictor-core's README and `predictor-core/src/model.rs`): embedding `act(W_e x + b_e)`; encoder LSTM
over the embeddings (gates i, f, g, o; `c' = f c + i g`, `h' = o tanh(c')`), from the zero state over the last W frames
(or all frames when streaming); decoder LSTM from the context over one-hot inputs of V + 1 (column V = START, or the
last observed action), projection `W_p h + b_p`, log-softmax. With END (action V - 1), a beam that has emitted END
stays at END with probability 1. Beam search keeps the K best prefixes by summed log-probability.
"""

import argparse
import json
import os

import numpy as np
from safetensors.numpy import save_file

CASES = [
    # name, kind, F, E, H, V, activation, END, decoder start, window, LSTM naming, K, N, frames, seed
    dict(name="anticipation_window", kind="anticipation", F=6, E=8, H=5, V=5, activation="relu", end=True,
         decoder_start="start-token", window=3, lstm="cell", K=4, N=4, frames=5, seed=1, end_bias=1.0),
    dict(name="anticipation_streaming_lstm", kind="anticipation", F=4, E=6, H=7, V=6, activation="tanh", end=False,
         decoder_start="last-observed", window=0, lstm="lstm", K=5, N=3, frames=6, seed=2, last_action=2),
    dict(name="intention_identity", kind="intention", F=5, E=4, H=6, V=4, activation="identity", end=False,
         decoder_start="start-token", window=2, lstm="cell", K=0, N=0, frames=5, seed=3),
]


def weights(case):
    """The weights of a case, drawn from a seeded numpy generator and rounded to float32 (both back ends use them)."""
    rng = np.random.default_rng(case["seed"])
    F, E, H, V = case["F"], case["E"], case["H"], case["V"]
    u = lambda *shape: rng.uniform(-0.8, 0.8, size=shape).astype(np.float32)
    w = {
        "embed.weight": u(E, F), "embed.bias": u(E),
        "encoder.weight_ih": u(4 * H, E), "encoder.weight_hh": u(4 * H, H),
        "encoder.bias_ih": u(4 * H), "encoder.bias_hh": u(4 * H),
        "proj.weight": u(V, H) * 2.0, "proj.bias": u(V),
    }
    if case["kind"] == "anticipation":
        w.update({
            "decoder.weight_ih": u(4 * H, V + 1), "decoder.weight_hh": u(4 * H, H),
            "decoder.bias_ih": u(4 * H), "decoder.bias_hh": u(4 * H),
        })
    # A raised END logit, so some beams end early and END's absorption is exercised.
    w["proj.bias"][V - 1] += case.get("end_bias", 0.0)
    frames = rng.uniform(-1.5, 1.5, size=(case["frames"], F)).astype(np.float32)
    return w, frames


def file_names(case, w):
    """The tensor names in the file: nn.LSTMCell's, or a one-layer nn.LSTM's (`_l0` suffix)."""
    if case["lstm"] == "cell":
        return dict(w)
    out = {}
    for k, v in w.items():
        if k.startswith(("encoder.", "decoder.")):
            k = k + "_l0"
        out[k] = v
    return out


class NumpyModel:
    """The equations in float64."""

    def __init__(self, case, w):
        self.case = case
        self.w = {k: v.astype(np.float64) for k, v in w.items()}

    def embed(self, x):
        z = self.w["embed.weight"] @ x.astype(np.float64) + self.w["embed.bias"]
        return {"relu": lambda a: np.maximum(a, 0.0), "tanh": np.tanh, "identity": lambda a: a}[self.case["activation"]](z)

    def cell(self, prefix, x, h, c):
        z = self.w[prefix + ".weight_ih"] @ x + self.w[prefix + ".weight_hh"] @ h
        z = z + self.w[prefix + ".bias_ih"] + self.w[prefix + ".bias_hh"]
        H = h.shape[0]
        sig = lambda a: 1.0 / (1.0 + np.exp(-a))
        i, f, g, o = sig(z[:H]), sig(z[H:2 * H]), np.tanh(z[2 * H:3 * H]), sig(z[3 * H:])
        c = f * c + i * g
        return o * np.tanh(c), c

    def zero(self):
        H = self.case["H"]
        return np.zeros(H), np.zeros(H)

    def encode(self, frames):
        h, c = self.zero()
        for x in frames:
            h, c = self.cell("encoder", self.embed(x), h, c)
        return h, c

    def decoder_step(self, state, inp):
        x = np.zeros(self.case["V"] + 1)
        x[inp] = 1.0
        h, c = self.cell("decoder", x, *state)
        logits = self.w["proj.weight"] @ h + self.w["proj.bias"]
        m = logits.max()
        lp = logits - m - np.log(np.exp(logits - m).sum())
        return (h, c), lp

    def intention(self, frames, window):
        out = []
        for t in range(len(frames)):
            lo = 0 if window == 0 else max(0, t + 1 - window)
            h, _ = self.encode(frames[lo:t + 1])
            logits = self.w["proj.weight"] @ h + self.w["proj.bias"]
            e = np.exp(logits - logits.max())
            out.append(e / e.sum())
        return out


class TorchModel:
    """The same model from torch.nn modules, in float32."""

    def __init__(self, case, w):
        import torch

        self.torch = torch
        self.case = case
        F, E, H, V = case["F"], case["E"], case["H"], case["V"]
        t = lambda a: torch.from_numpy(np.ascontiguousarray(a))
        self.embed_mod = torch.nn.Linear(F, E)
        self.embed_mod.load_state_dict({"weight": t(w["embed.weight"]), "bias": t(w["embed.bias"])})
        self.proj = torch.nn.Linear(H, V)
        self.proj.load_state_dict({"weight": t(w["proj.weight"]), "bias": t(w["proj.bias"])})
        self.cells = {}
        for prefix, inputs in [("encoder", E), ("decoder", V + 1)]:
            if prefix + ".weight_ih" not in w:
                continue
            cell = torch.nn.LSTMCell(inputs, H)
            cell.load_state_dict({k: t(w[f"{prefix}.{k}"]) for k in ["weight_ih", "weight_hh", "bias_ih", "bias_hh"]})
            self.cells[prefix] = cell

    def _np(self, x):
        return x.detach().numpy().astype(np.float64)

    def embed(self, x):
        with self.torch.no_grad():
            z = self.embed_mod(self.torch.from_numpy(x))
            return {"relu": self.torch.relu, "tanh": self.torch.tanh, "identity": lambda a: a}[self.case["activation"]](z)

    def zero(self):
        H = self.case["H"]
        return self.torch.zeros(1, H), self.torch.zeros(1, H)

    def encode(self, frames):
        h, c = self.zero()
        with self.torch.no_grad():
            for x in frames:
                h, c = self.cells["encoder"](self.embed(x).unsqueeze(0), (h, c))
        return h, c

    def decoder_step(self, state, inp):
        with self.torch.no_grad():
            x = self.torch.zeros(1, self.case["V"] + 1)
            x[0, inp] = 1.0
            h, c = self.cells["decoder"](x, state)
            lp = self.torch.log_softmax(self.proj(h), dim=-1)[0]
        return (h, c), self._np(lp)

    def intention(self, frames, window):
        out = []
        with self.torch.no_grad():
            for t in range(len(frames)):
                lo = 0 if window == 0 else max(0, t + 1 - window)
                h, _ = self.encode(frames[lo:t + 1])
                out.append(self._np(self.torch.softmax(self.proj(h), dim=-1)[0]))
        return out

    def state_np(self, state):
        return self._np(state[0][0]), self._np(state[1][0])


def beam_search(model, context, first, K, N, end):
    """The K best prefixes by summed log-probability; ties (absent with these weights, checked) by parent rank, then
    step log-probability, then action id, as the core breaks them."""
    hyps = [dict(actions=[], score=0.0, state=context, finished=False)]
    gaps = []
    for t in range(N):
        cands = []
        for p, hyp in enumerate(hyps):
            if hyp["finished"]:
                cands.append((hyp["score"], p, 0.0, end, None))
                continue
            inp = first if t == 0 else hyp["actions"][-1]
            state, lp = model.decoder_step(hyp["state"], inp)
            for a, step in enumerate(lp):
                cands.append((hyp["score"] + step, p, step, a, state))
        cands.sort(key=lambda c: (-c[0], c[1], -c[2], c[3]))
        scores = [c[0] for c in cands]
        gaps += [scores[i] - scores[i + 1] for i in range(min(K, len(scores) - 1))]
        nxt = []
        for score, p, _, a, state in cands[:K]:
            parent = hyps[p]
            nxt.append(dict(actions=parent["actions"] + [a], score=score,
                            state=state if state is not None else parent["state"],
                            finished=parent["finished"] or (end is not None and a == end)))
        hyps = nxt
    return [dict(actions=h["actions"], log_prob=float(h["score"])) for h in hyps], min(gaps)


def greedy_distributions(model, context, first, N, end):
    """The decoder's full distribution at every step of greedy decoding (argmax fed back; after END, END)."""
    state, inp, dists, actions, done = context, first, [], [], False
    for _ in range(N):
        if done:
            actions.append(end)
            dists.append(None)
            continue
        state, lp = model.decoder_step(state, inp)
        dists.append([float(x) for x in np.exp(lp)])
        inp = int(np.argmax(lp))
        actions.append(inp)
        done = end is not None and inp == end
    return actions, dists


def run(case, backend, out_dir):
    w, frames = weights(case)
    model = TorchModel(case, w) if backend == "torch" else NumpyModel(case, w)
    as_np = (lambda s: model.state_np(s)) if backend == "torch" else (lambda s: s)
    ref = dict(case=case, backend=backend, frames=[[float(x) for x in f] for f in frames])
    W = case["window"]
    if case["kind"] == "anticipation":
        V = case["V"]
        observed = frames if W == 0 else frames[-W:]
        context = model.encode(observed)
        h, c = as_np(context)
        ref["context"] = dict(h=[float(x) for x in h], c=[float(x) for x in c])
        first = V if case["decoder_start"] == "start-token" else case["last_action"]
        end = V - 1 if case["end"] else None
        ref["greedy_actions"], ref["greedy_distributions"] = greedy_distributions(model, context, first, case["N"], end)
        ref["beams"], gap = beam_search(model, context, first, case["K"], case["N"], end)
        # Float32 rounding must not be able to reorder the beams the test compares.
        assert gap > 1e-4, f"{case['name']}: near-tie of {gap} between beams; choose another seed"
    else:
        ref["intention"] = [[float(x) for x in p] for p in model.intention(frames, W)]
    # The label names in id order (END's last when the model has END): `anticipate import` refuses a model without.
    V = case["V"]
    labels = [f"a{i}" for i in range(V - 1)] + ["END"] if case["end"] else [f"a{i}" for i in range(V)]
    meta = dict(kind=case["kind"], activation=case["activation"], end=case["end"],
                decoder_start=case["decoder_start"], window=W, labels=labels)
    os.makedirs(out_dir, exist_ok=True)
    # The options and names the shapes cannot carry go into a name map next to the file (the test passes it to the
    # importer; a safetensors file can carry the names itself, as `save_file(..., metadata={"labels": json.dumps(labels)})`).
    with open(os.path.join(out_dir, case["name"] + ".map.json"), "w") as f:
        json.dump(meta, f, indent=1, sort_keys=True)
        f.write("\n")
    save_file(file_names(case, w), os.path.join(out_dir, case["name"] + ".safetensors"))
    with open(os.path.join(out_dir, case["name"] + ".json"), "w") as f:
        json.dump(ref, f, indent=1, sort_keys=True)
        f.write("\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--backend", choices=["torch", "numpy"], default="torch")
    ap.add_argument("--out", default=os.path.join("host-trainer", "tests", "fixtures", "pytorch"))
    args = ap.parse_args()
    for case in CASES:
        run(case, args.backend, args.out)
        print("wrote", os.path.join(args.out, case["name"]), "(.safetensors, .json, .map.json)")


if __name__ == "__main__":
    main()
