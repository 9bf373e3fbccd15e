"""Fault identification: rule-based evidence and the JSON-stored linear classifier."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression

from epicycle.errors import ConfigError
from epicycle.rules.identify import Evidence, LinearClassifier, identify, train_classifier


def test_identify_prefers_located_strongest_evidence() -> None:
    ev = [
        Evidence("unknown", "unknown", None, 50.0, 2),
        Evidence("sun", "sun", None, 4.0, 1),
        Evidence("planet2", "planet", 2, 9.0, 1),
        Evidence("ring", "ring", None, 30.0, 0),
    ]
    assert identify(ev) == ("planet", 2)
    assert identify([ev[0]]) == ("unknown", None)
    assert identify([ev[3]]) == ("none", None)
    # a higher level beats a higher score
    assert identify([*ev, Evidence("sun", "sun", None, 3.0, 2)]) == ("sun", None)


def _clusters(seed: int, labels: tuple[str, ...]) -> tuple[pd.DataFrame, list[str]]:
    rng = np.random.default_rng(seed)
    rows, y = [], []
    for i, lab in enumerate(labels):
        centre = np.zeros(4)
        centre[i % 4] = 3.0
        rows.append(rng.normal(centre, 1.0, size=(80, 4)) * [1, 10, 0.1, 1])
        y += [lab] * 80
    return pd.DataFrame(np.vstack(rows), columns=["f0", "f1", "f2", "f3"]), y


@pytest.mark.parametrize("kind", ["lda", "logistic"])
@pytest.mark.parametrize("labels", [("none", "sun"), ("none", "sun", "planet1", "ring")])
def test_classifier_json_matches_sklearn(kind: str, labels: tuple[str, ...]) -> None:
    table, y = _clusters(0, labels)
    clf = train_classifier(table, y, ["f0", "f1", "f2", "f3"], kind=kind)  # type: ignore[arg-type]
    again = LinearClassifier.from_dict(json.loads(json.dumps(clf.to_dict())))
    x = table.to_numpy()
    z = (x - x.mean(axis=0)) / x.std(axis=0)
    ref = (
        LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")
        if kind == "lda"
        else LogisticRegression(max_iter=2000)
    ).fit(z, y)
    assert (again.predict(x) == ref.predict(z)).all()
    fresh, y_fresh = _clusters(1, labels)
    assert np.mean(again.predict_table(fresh) == np.array(y_fresh)) > 0.85


def test_classifier_shape_errors() -> None:
    table, y = _clusters(0, ("none", "sun", "ring"))
    doc = train_classifier(table, y, ["f0", "f1", "f2", "f3"]).to_dict()
    doc["coef"] = doc["coef"][:2]
    with pytest.raises(ConfigError) as err:
        LinearClassifier.from_dict(doc)
    assert err.value.key == "classifier.coef"
    with pytest.raises(ConfigError, match="malformed"):
        LinearClassifier.from_dict({"features": ["a"]})
