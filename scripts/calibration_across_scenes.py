"""Does a calibration fitted on val scenes hold on the (disjoint) test scenes? Maps compared.

    python scripts/calibration_across_scenes.py out/paper/checkpoints/riskmonitor.safetensors \
        out/paper/data

For a checkpoint and a `bench paper` data directory (val_nominal, val_critical, test_nominal,
test_critical bags), the members' risks after the checkpoint's prior shift are calibrated by
maps fitted on the val bags: isotonic and Platt on the pooled val frames (the recipe's kind of
map), isotonic on val critical frames alone (the best a critical-only map can do), and a
context-aware map: logistic regression on the logit, a critical-vs-nominal score of the frame's
tokens (a logistic regression on the plan token, the mean motion token and log(1 + N_a)) and
their product. Printed per map: ECE (10 / 15 bins), AUROC and AP out of fold on val (5 folds by
sequence) and on each test set; then the reliability bins of the pooled isotonic map on val
critical and test critical. Needs scikit-learn (the `test` extra).
"""
import argparse

import numpy as np
from sklearn.isotonic import IsotonicRegression
from sklearn.linear_model import LogisticRegression

from riskmonitor_ros import calibration, dataset, metrics, training
from riskmonitor_ros.checkpoint import load_checkpoint

SETS = ('nominal', 'critical')


def frames(model, shift, bags):
    """Return a dict of the bags' frames: z (shifted mean logit), X (context features), y,
    crit (from a critical bag), seq."""
    data = dataset.load_dataset(bags, d=model.cfg.d, n_modes=model.cfg.n_modes)
    _, members = training.score_dataset(model, data, progress=True)
    shifted = calibration.sigmoid(calibration.logit(members) + shift[:, None])
    n_agents = np.diff(data.offsets)
    per_agent = data.motion_tokens.astype(np.float32).mean(axis=1)  # (agents, d), modes' mean
    padded = np.vstack([per_agent, np.zeros((1, per_agent.shape[1]), np.float32)])
    sums = np.add.reduceat(padded, data.offsets[:-1], axis=0)
    mean_motion = np.where(n_agents[:, None] > 0, sums / np.maximum(n_agents, 1)[:, None], 0)
    return {'z': calibration.logit(shifted.mean(axis=0)),
            'X': np.hstack([data.plan_token, mean_motion, np.log1p(n_agents)[:, None]]),
            'y': data.labels.astype(int),
            'crit': np.array(['critical' in str(data.bag_paths[i]) for i in data.bag_index]),
            'seq': data.sequence}


def subset(d, mask):
    return {k: v[mask] for k, v in d.items()}


def isotonic():
    return IsotonicRegression(out_of_bounds='clip', y_min=0, y_max=1)


def fit(kind, d):
    """Return predict(frames) -> risk of a map fitted on frames d."""
    if kind == 'isotonic, pooled val':
        m = isotonic().fit(d['z'], d['y'])
        return lambda e: m.predict(e['z'])
    if kind == 'Platt, pooled val':
        m = LogisticRegression(C=1e4).fit(d['z'][:, None], d['y'])
        return lambda e: m.predict_proba(e['z'][:, None])[:, 1]
    if kind == 'isotonic, val critical only':
        m = isotonic().fit(d['z'][d['crit']], d['y'][d['crit']])
        return lambda e: m.predict(e['z'])
    context = LogisticRegression(C=0.1, max_iter=2000).fit(d['X'], d['crit'])

    def features(e):
        c = context.decision_function(e['X'])
        return np.c_[e['z'], c, e['z'] * c]
    m = LogisticRegression(C=1e4, max_iter=2000).fit(features(d), d['y'])
    predict = (lambda e: m.predict_proba(features(e))[:, 1])
    predict.context = context
    return predict


KINDS = ('isotonic, pooled val', 'Platt, pooled val', 'isotonic, val critical only',
         'context-aware logistic')


def scores(d, risk):
    """Return 'ECE10/ECE15 AUROC AP' of risk on frames d, in %."""
    y = d['y']
    return (f'{100 * metrics.expected_calibration_error(y, risk):4.1f} / '
            f'{100 * metrics.expected_calibration_error(y, risk, 15):4.1f}  '
            f'{100 * metrics.auroc(y, risk):4.1f}  '
            f'{100 * metrics.average_precision(y, risk):4.1f}')


def reliability(d, risk):
    """Return the 10 bins' 'frames: predicted -> observed' as text."""
    bins = np.minimum((risk * 10).astype(int), 9)
    return '  '.join(f'{(bins == b).sum()}: {risk[bins == b].mean():.2f}->'
                     f'{d["y"][bins == b].mean():.2f}' for b in range(10) if (bins == b).any())


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('checkpoint')
    parser.add_argument('data', help="a bench paper run's data directory")
    args = parser.parse_args()
    model, _ = load_checkpoint(args.checkpoint)
    shift = np.asarray(model.calibration.member_shift)
    model.calibration = None  # raw member risks; the prior shift is applied here
    val = frames(model, shift, [f'{args.data}/val_{s}' for s in SETS])
    test = {s: frames(model, shift, [f'{args.data}/test_{s}']) for s in SETS}
    _, run = np.unique(val['seq'], return_inverse=True)
    folds = np.random.default_rng(0).integers(0, 5, run.max() + 1)[run]  # whole sequences
    print(f'val: {len(val["y"])} frames, {val["crit"].mean():.1%} critical; '
          f'test: ' + ', '.join(f'{s} {len(d["y"])}' for s, d in test.items()))
    print('ECE 10 / 15 bins, AUROC, AP (%)')
    for kind in KINDS:
        oof = np.empty(len(val['y']))
        for k in range(5):
            oof[folds == k] = fit(kind, subset(val, folds != k))(subset(val, folds == k))
        predict = fit(kind, val)
        print(f'{kind}:')
        for s in SETS:
            mask = val['crit'] == (s == 'critical')
            print(f'  val {s:8s} out of fold  {scores(subset(val, mask), oof[mask])}')
        for s, d in test.items():
            print(f'  test {s:8s}              {scores(d, predict(d))}')
        if hasattr(predict, 'context'):
            flagged = {s: (predict.context.decision_function(d['X']) > 0).mean()
                       for s, d in test.items()}
            print('  context score says critical: ' + ', '.join(
                f'test {s} {v:.1%}' for s, v in flagged.items()))
    predict = fit(KINDS[0], val)
    crit = subset(val, val['crit'])
    print('reliability of the pooled isotonic map, frames: predicted -> observed')
    print(f'  val critical   {reliability(crit, predict(crit))}')
    print(f'  test critical  {reliability(test["critical"], predict(test["critical"]))}')


if __name__ == '__main__':
    main()
