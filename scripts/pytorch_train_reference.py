#!/usr/bin/env python3
"""The anticipation model trained and cross-validated in PyTorch, as the outside reference describes its setup.

A check of `anticipate cross-validate` against PyTorch on the same machine, with as many training seeds as wanted:
`data/reference-cad120-like/README.md` gives the figures of one PyTorch run (one seed); this script runs
the setup that README describes, so that both trainers' seed-to-seed spread can be compared.

Setup (from that README): windows of W = 3 past frames -> N = 8 future actions at every frame with at least one
future frame, futures past a sequence's end padded with END (11 classes); Linear 32 -> 50, ReLU, dropout 0.2;
LSTMCell 50 -> 20 over the window from the zero state; LSTMCell 12 -> 20 from the encoder's final state, its input
the one-hot of START then of the previous target (teacher forcing); Linear 20 -> 11. Adam, learning rate 1e-3,
batch 32, loss the sum over the 8 steps of the batch-mean cross-entropy. 4-fold cross-validation by `group` (the test
fold one subject); early stopping on the teacher-forced validation loss of 15 % of the training sequences, patience
20, the best epoch's weights restored. PyTorch's default initialisation, one CPU thread.

Evaluation, as `anticipate cross-validate` does it: greedy decoding and beam search (K = 11, END absorbing: a beam
that has emitted END keeps its score and continues with END), per-step micro F1 (for single-label predictions, the
accuracy) over the steps whose true action is a real one, the 11 beams' probability mass averaged over the windows.

    pip install torch==2.15.0 numpy safetensors      # about 5 GB with its CUDA libraries; not needed by CI
    python3 scripts/pytorch_train_reference.py --seeds 0-9 --jobs 2 --json /tmp/torch-cv.json   # about 7 minutes here
    python3 scripts/pytorch_train_reference.py --seeds 0 --safetensors /tmp/torch-models
    python3 scripts/pytorch_train_reference.py --data segments.csv --columns-prefix skel_ --seeds 0-9 --jobs 2

The features are the CSV's columns `f<digits>`, or with `--columns-prefix P` the columns whose name starts with P, in
file order (e.g. `skel_` for the skeleton block of the real CAD-120 `segments.csv`); the embedding's input size and the
number of classes (the CSV's labels + END) follow from the data, the 32 features and 11 classes above being the
reference's.

With `--safetensors DIR` each fold's model is written as `DIR/seed<S>-fold<G>.safetensors` under the names
`anticipate import` reads (`embed.*`, `encoder.*`, `decoder.*`, `proj.*`), so the core's own evaluation of the same
weights can be compared with this script's. Label ids are the label names in sorted order (END = 10, START = 11); each
file's `__metadata__` entry `labels` names them in that order (a JSON array, END last), so `anticipate import` gives
the blob its label names and `anticipate evaluate` matches the CSV's labels to them by name.
"""

import argparse
import csv
import json
import math
import os
import random
import statistics
import sys
import time

import torch
import torch.nn as nn

W, N, K = 3, 8, 11
EMBED, HIDDEN, DROPOUT, LR, BATCH, PATIENCE, VAL_FRACTION, MAX_EPOCHS = 50, 20, 0.2, 1e-3, 32, 20, 0.15, 300


def load(path, prefix=None):
    """Sequences of the interchange CSV (`sequence,frame,label,group,f0..`), labels by sorted name; the features the
    columns `f<digits>`, or those whose name starts with `prefix`."""
    rows = [r for r in csv.reader(open(path)) if r and not r[0].startswith("#")]
    head, rows = rows[0], rows[1:]
    col = {h: i for i, h in enumerate(head)}
    feats = [i for i, h in enumerate(head) if (h.startswith(prefix) if prefix else h[0] == "f" and h[1:].isdigit())]
    names = sorted({r[col["label"]] for r in rows})
    seqs = {}
    for r in rows:
        s = seqs.setdefault(r[col["sequence"]], {"group": r[col["group"]], "x": [], "y": []})
        s["x"].append([float(r[i]) for i in feats])
        s["y"].append(names.index(r[col["label"]]))
    return list(seqs.values()), names, len(feats)


def windows(seqs, idx, end):
    xs, ys = [], []
    for i in idx:
        x, y = seqs[i]["x"], seqs[i]["y"]
        for t in range(W - 1, len(y) - 1):
            xs.append(x[t - W + 1 : t + 1])
            future = y[t + 1 : t + 1 + N]
            ys.append(future + [end] * (N - len(future)))
    return torch.tensor(xs, dtype=torch.float32), torch.tensor(ys, dtype=torch.long)


class Model(nn.Module):
    def __init__(self, features, vocab):
        super().__init__()
        self.vocab = vocab
        self.embed = nn.Linear(features, EMBED)
        self.drop = nn.Dropout(DROPOUT)
        self.encoder = nn.LSTMCell(EMBED, HIDDEN)
        self.decoder = nn.LSTMCell(vocab + 1, HIDDEN)
        self.proj = nn.Linear(HIDDEN, vocab)

    def context(self, x):
        h = torch.zeros(x.shape[0], HIDDEN)
        c = torch.zeros(x.shape[0], HIDDEN)
        for t in range(x.shape[1]):
            h, c = self.encoder(self.drop(torch.relu(self.embed(x[:, t]))), (h, c))
        return h, c

    def step(self, inp, hc):
        h, c = self.decoder(nn.functional.one_hot(inp, self.vocab + 1).float(), hc)
        return torch.log_softmax(self.proj(h), -1), (h, c)

    def loss(self, x, y):
        hc = self.context(x)
        inp = torch.full((x.shape[0],), self.vocab, dtype=torch.long)
        total = 0.0
        for t in range(N):
            lp, hc = self.step(inp, hc)
            total = total + nn.functional.nll_loss(lp, y[:, t])
            inp = y[:, t]
        return total


def beam_search(m, x, end):
    """The K most probable futures (actions, log-probability), most probable first; END absorbing; ties as the
    core breaks them (higher parent rank, then higher step log-probability, then lower action)."""
    hyps = [([], 0.0, m.context(x[None]), False)]
    for t in range(N):
        cands = []
        for p, (acts, score, hc, done) in enumerate(hyps):
            if done:
                cands.append((score, p, 0.0, end, None))
                continue
            lp, hc2 = m.step(torch.tensor([m.vocab if t == 0 else acts[-1]]), hc)
            for a, s in enumerate(lp[0].tolist()):
                cands.append((score + s, p, s, a, hc2))
        cands.sort(key=lambda c: (-c[0], c[1], -c[2], c[3]))
        hyps = [
            (hyps[p][0] + [a], score, hc if hc is not None else hyps[p][2], hyps[p][3] or a == end)
            for score, p, _, a, hc in cands[:K]
        ]
    return [(acts, score) for acts, score, _, _ in hyps]


def greedy(m, x, end):
    hc, inp, acts = m.context(x[None]), m.vocab, []
    for _ in range(N):
        if acts and acts[-1] == end:
            acts.append(end)
            continue
        lp, hc = m.step(torch.tensor([inp]), hc)
        inp = int(torch.argmax(lp[0]))
        acts.append(inp)
    return acts


def fold(seqs, features, vocab, test_group, seed, fold_index, save, labels=None):
    end = vocab - 1
    random.seed(seed * 100 + fold_index)
    torch.manual_seed(seed * 100 + fold_index)
    train = [i for i, s in enumerate(seqs) if s["group"] != test_group]
    test = [i for i, s in enumerate(seqs) if s["group"] == test_group]
    random.shuffle(train)
    n_val = round(VAL_FRACTION * len(train))
    xt, yt = windows(seqs, train[n_val:], end)
    xv, yv = windows(seqs, train[:n_val], end)
    xs, ys = windows(seqs, test, end)
    m = Model(features, vocab)
    opt = torch.optim.Adam(m.parameters(), lr=LR)
    best, best_state, bad, epochs, epoch_s = float("inf"), None, 0, 0, []
    while bad < PATIENCE and epochs < MAX_EPOCHS:
        t0 = time.perf_counter()
        m.train()
        perm = torch.randperm(len(xt))
        for b in range(0, len(xt), BATCH):
            i = perm[b : b + BATCH]
            opt.zero_grad()
            m.loss(xt[i], yt[i]).backward()
            opt.step()
        epoch_s.append(time.perf_counter() - t0)
        m.eval()
        with torch.no_grad():
            val = m.loss(xv, yv).item()
        epochs += 1
        if val < best:
            best, bad, best_state = val, 0, {k: v.clone() for k, v in m.state_dict().items()}
        else:
            bad += 1
    m.load_state_dict(best_state)
    m.eval()
    if save:
        from safetensors.torch import save_file

        # The label names in id order (END last), which `anticipate import` reads from the metadata.
        metadata = {"labels": json.dumps(labels)} if labels else None
        save_file({k: v.contiguous() for k, v in m.state_dict().items()}, os.path.join(save, f"seed{seed}-fold{fold_index}.safetensors"), metadata=metadata)
    hits_g, hits_b, ends_b, support, mass = [0] * N, [0] * N, [0] * N, [0] * N, 0.0
    with torch.no_grad():
        for x, y in zip(xs, ys.tolist()):
            beams = beam_search(m, x, end)
            g = greedy(m, x, end)
            mass += sum(math.exp(s) for _, s in beams)
            for t in range(N):
                if y[t] == end:
                    continue
                support[t] += 1
                hits_g[t] += g[t] == y[t]
                hits_b[t] += beams[0][0][t] == y[t]
                ends_b[t] += beams[0][0][t] == end
    return {
        "test_group": test_group,
        "epochs": epochs,
        "train_windows": len(xt),
        "epoch_ms_median": 1e3 * statistics.median(epoch_s),
        "greedy": [h / s for h, s in zip(hits_g, support)],
        "beam": [h / s for h, s in zip(hits_b, support)],
        "beam_end_rate": [h / s for h, s in zip(ends_b, support)],
        "mass": mass / len(xs),
    }


def seeds_of(text):
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.path.join(os.path.dirname(__file__), "../data/reference-cad120-like/data.csv"))
    ap.add_argument("--columns-prefix", help="the feature columns are those whose name starts with this (default f<digits>)")
    ap.add_argument("--seeds", default="0", help="training seeds, e.g. 0-9 or 0,3,5")
    ap.add_argument("--json", help="write every fold's figures here")
    ap.add_argument("--safetensors", help="write each fold's model into this directory")
    ap.add_argument("--jobs", type=int, default=1, help="folds trained at once (each on one thread)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    seqs, names, features = load(args.data, args.columns_prefix)
    vocab = len(names) + 1
    groups = sorted({s["group"] for s in seqs})
    if args.safetensors:
        os.makedirs(args.safetensors, exist_ok=True)
    seeds = seeds_of(args.seeds)
    tasks = [(seqs, features, vocab, g, seed, k, args.safetensors, names + ["END"]) for seed in seeds for k, g in enumerate(groups)]
    if args.jobs > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(args.jobs, initializer=torch.set_num_threads, initargs=(1,)) as pool:
            results = pool.starmap(fold, tasks)
    else:
        results = [fold(*t) for t in tasks]
    runs = []
    for i, seed in enumerate(seeds):
        folds = results[i * len(groups) : (i + 1) * len(groups)]
        runs.append({"seed": seed, "folds": folds})
        print(f"seed {seed}: best beam", " ".join(f"{statistics.mean(f['beam'][t] for f in folds):.3f}" for t in range(N)), file=sys.stderr)
    # Mean over seeds of each seed's 4-fold mean, and the spread between seeds.
    print(f"{len(runs)} seeds, mean (sd between seeds) of the 4-fold means")
    for key in ["greedy", "beam", "beam_end_rate"]:
        per_seed = [[statistics.mean(f[key][t] for f in r["folds"]) for t in range(N)] for r in runs]
        sd = lambda t: statistics.stdev(p[t] for p in per_seed) if len(per_seed) > 1 else 0.0
        print(f"  {key:14}", " ".join(f"{statistics.mean(p[t] for p in per_seed):.3f} ({sd(t):.3f})" for t in range(N)))
    print(f"  mass           {statistics.mean(statistics.mean(f['mass'] for f in r['folds']) for r in runs):.3f}")
    epochs = [f["epochs"] for r in runs for f in r["folds"]]
    times = [f["epoch_ms_median"] for r in runs for f in r["folds"]]
    print(f"  epochs run {min(epochs)}-{max(epochs)}; training epoch {min(times):.0f}-{max(times):.0f} ms (median per fold)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(runs, f, indent=1)


if __name__ == "__main__":
    main()
