"""Which token-space distance flags frames of a scene kind never seen in training? Chosen on val.

    python scripts/shift_signals.py out/paper_uniad --perception uniad

On a `bench paper` run's data stage (its train, val and test bags), every signal is fitted on
the train frames without the held-out kind (`--held-out`, default the shift study's `side`), and
scored by the AUROC of held-out-kind frames against the others: on the val frames (where a
signal would be chosen) and on both test sets' frames together (what the shift study reports).
The signals: the node's shift score (shift.py: Mahalanobis distance on K principal directions
plus the residual off them), Mahalanobis distance and squared residual on 4 / 16 / 64
principal directions, the mean distance to the 10 nearest train frames in whitened principal
coordinates, and the Mahalanobis distance of the plan token and of the mean motion token
alone. Needs scikit-learn (the `test` extra).
"""
import argparse
from pathlib import Path

import numpy as np
from sklearn.decomposition import PCA
from sklearn.neighbors import NearestNeighbors

from riskmonitor_ros import metrics, shift
from riskmonitor_bench.evaluation import actionable, paper

KNN_REFERENCE_FRAMES = 6000  # train frames the nearest neighbours are searched among


def mahalanobis(pca):
    """Return a signal: squared whitened distance in pca's directions."""
    return lambda x: np.sum(pca.transform(x) ** 2 / pca.explained_variance_, axis=1)


def residual(pca):
    """Return a signal: squared distance off pca's directions."""
    return lambda x: np.sum((x - pca.inverse_transform(pca.transform(x))) ** 2, axis=1)


def signals(train, seed=0):
    """Return {name: function of features (F, 2d) -> scores (F,)} fitted on train features."""
    out = {'shift score (shipped)': shift.fit_shift(train).score}
    for k in (4, 16, 64):
        pca = PCA(k).fit(train)
        out[f'Mahalanobis, {k} directions'] = mahalanobis(pca)
        out[f'residual off {k} directions'] = residual(pca)
    rng = np.random.default_rng(seed)
    reference = train[rng.choice(len(train), min(len(train), KNN_REFERENCE_FRAMES),
                                 replace=False)]
    for k in (16, 64):
        pca = PCA(k, whiten=True).fit(train)
        neighbours = NearestNeighbors(n_neighbors=10).fit(pca.transform(reference))
        out[f'10 nearest train frames, {k} directions'] = (
            lambda x, pca=pca, nn=neighbours: nn.kneighbors(pca.transform(x))[0].mean(axis=1))
    d = train.shape[1] // 2
    for part, cols in (('plan token', slice(0, d)), ('mean motion token', slice(d, None))):
        pca = PCA(16).fit(train[:, cols])
        out[f'Mahalanobis, 16 directions, {part} alone'] = (
            lambda x, f=mahalanobis(pca), cols=cols: f(x[:, cols]))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('out', type=Path, help='a bench paper output directory (its data stage)')
    parser.add_argument('--perception', default='ideal', help="the run's --perception")
    parser.add_argument('--held-out', default=actionable.HELD_OUT_KIND,
                        help='the scene kind left out of training')
    args = parser.parse_args()
    bench = paper.Bench(args.out, paper.BenchSettings.full(perception=args.perception),
                        progress=False)
    train, val, tests = bench.sets()
    keep = actionable.kinds_of(train.frames) != args.held_out
    x_train = shift.frame_features(train.tokens)[keep]
    x_val = shift.frame_features(val.tokens)
    unseen_val = actionable.kinds_of(val.frames) == args.held_out
    x_test = np.concatenate([shift.frame_features(t.tokens) for t in tests.values()])
    unseen_test = np.concatenate([actionable.kinds_of(t.frames) == args.held_out
                                  for t in tests.values()])
    print(f'{len(x_train)} train frames without {args.held_out}; {args.held_out} frames: '
          f'val {unseen_val.sum()} of {unseen_val.size}, test {unseen_test.sum()} of '
          f'{unseen_test.size}')
    print('| signal | val AUROC | test AUROC |\n|---|---|---|')
    for name, signal in signals(x_train).items():
        print(f'| {name} | {100 * metrics.auroc(unseen_val, signal(x_val)):.1f} | '
              f'{100 * metrics.auroc(unseen_test, signal(x_test)):.1f} |', flush=True)


if __name__ == '__main__':
    main()
