"""Locomotion classifiers (section 5.2) as scikit-learn estimators on standardised features.

k-nearest neighbours (k = 1, 3, 5, 7), Mahalanobis distance to each class (as Yin and Pai
2003 use for motion), and support vector machines with linear and RBF kernels. Each is a
pipeline (standardise, then classify) with ``fit`` returning self and ``predict`` /
``predict_proba``. :class:`LocomotionModel` (a saved, refittable model) lives in
:mod:`fwd.analysis.model` and is re-exported here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.calibration import CalibratedClassifierCV
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted

from fwd.errors import ModelError

CLASSIFIERS = ("knn1", "knn3", "knn5", "knn7", "mahalanobis", "svm_linear", "svm_rbf")


class MahalanobisClassifier(ClassifierMixin, BaseEstimator):
    """Nearest class mean by Mahalanobis distance under each class's own covariance.

    Classes have few performances, so each covariance is shrunk toward the pooled one by
    ``shrinkage`` and a small ridge keeps it invertible. Probabilities are exp(-d²/2) of the
    class distances d, normalised, so the most probable class is the nearest one.
    """

    def __init__(self, shrinkage: float = 0.3, ridge: float = 1e-3) -> None:
        self.shrinkage = shrinkage
        self.ridge = ridge

    def fit(self, X: Any, y: Any) -> MahalanobisClassifier:
        X = np.asarray(X, dtype=float)
        y = np.asarray(y)
        self.classes_ = np.unique(y)
        self.n_features_in_ = X.shape[1]
        pooled = np.atleast_2d(np.cov(X, rowvar=False)) if len(X) > 1 else np.eye(X.shape[1])
        self.means_ = np.array([X[y == c].mean(axis=0) for c in self.classes_])
        precisions = []
        for c in self.classes_:
            members = X[y == c]
            own = np.atleast_2d(np.cov(members, rowvar=False)) if len(members) > 1 else pooled
            cov = (1.0 - self.shrinkage) * own + self.shrinkage * pooled + self.ridge * np.eye(X.shape[1])
            precisions.append(np.linalg.pinv(cov))
        self.precisions_ = np.array(precisions)
        return self

    def mahalanobis(self, X: Any) -> np.ndarray:
        """Squared Mahalanobis distance of each row to each class (n x classes)."""
        check_is_fitted(self, "means_")
        X = np.asarray(X, dtype=float)
        diff = X[:, None, :] - self.means_[None, :, :]
        return np.einsum("nci,cij,ncj->nc", diff, self.precisions_, diff)

    def predict_proba(self, X: Any) -> np.ndarray:
        log_like = -0.5 * self.mahalanobis(X)
        log_like -= log_like.max(axis=1, keepdims=True)
        like = np.exp(log_like)
        return like / like.sum(axis=1, keepdims=True)

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[np.argmin(self.mahalanobis(X), axis=1)]


class SVMClassifier(ClassifierMixin, BaseEstimator):
    """A support vector machine whose class probabilities come from sigmoid calibration.

    ``predict`` is the SVM's own decision; ``predict_proba`` is a calibrated copy fitted by
    cross-validation (scikit-learn retires ``SVC(probability=True)``). With too few
    performances per type to cross-validate, probabilities are one-hot on the prediction.
    """

    def __init__(self, kernel: str = "rbf", C: float = 1.0, gamma: str | float = "scale") -> None:
        self.kernel = kernel
        self.C = C
        self.gamma = gamma

    def _svc(self) -> SVC:
        return SVC(kernel=self.kernel, C=self.C, gamma=self.gamma)

    def fit(self, X: Any, y: Any) -> SVMClassifier:
        X = np.asarray(X, dtype=float)
        y = np.asarray(y)
        self.svc_ = self._svc().fit(X, y)
        self.classes_ = self.svc_.classes_
        self.n_features_in_ = X.shape[1]
        smallest = int(np.unique(y, return_counts=True)[1].min())
        self.calibrated_ = None
        if smallest >= 2:
            folds = min(3, smallest)
            self.calibrated_ = CalibratedClassifierCV(self._svc(), method="sigmoid", cv=folds, ensemble=False).fit(X, y)
        return self

    def predict(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "svc_")
        return self.svc_.predict(np.asarray(X, dtype=float))

    def predict_proba(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "svc_")
        X = np.asarray(X, dtype=float)
        if self.calibrated_ is not None:
            return self.calibrated_.predict_proba(X)
        predicted = self.svc_.predict(X)
        return (predicted[:, None] == self.classes_[None, :]).astype(float)


def make_classifier(name: str, **settings: Any) -> Pipeline:
    """A fresh (unfitted) standardise-then-classify pipeline by name (see CLASSIFIERS)."""
    return make_pipeline(StandardScaler(), _estimator(name, settings))


def _estimator(name: str, settings: dict[str, Any]) -> BaseEstimator:
    if name.startswith("knn") and name[3:].isdigit():
        return KNeighborsClassifier(n_neighbors=int(name[3:]), **settings)
    if name == "mahalanobis":
        return MahalanobisClassifier(**settings)
    if name == "svm_linear":
        return SVMClassifier(kernel="linear", **{"C": 1.0, **settings})
    if name == "svm_rbf":
        return SVMClassifier(kernel="rbf", **{"C": 10.0, "gamma": "scale", **settings})
    raise ModelError(f"unknown classifier {name!r}; known: {', '.join(CLASSIFIERS)}")


def fit_classifier(name: str, X: np.ndarray, y: np.ndarray, **settings: Any) -> Pipeline:
    """Fit by name; small classes are handled (k-NN's k never exceeds the training set)."""
    if len(X) == 0:
        raise ModelError("cannot fit a classifier on no feature vectors")
    if name.startswith("knn") and name[3:].isdigit():
        settings = {**settings}
        k = min(int(name[3:]), len(X))
        return make_pipeline(StandardScaler(), KNeighborsClassifier(n_neighbors=k, **settings)).fit(X, y)
    if name.startswith("svm") and len(np.unique(y)) < 2:
        raise ModelError("an SVM needs at least two locomotion types to train on")
    return make_classifier(name, **settings).fit(X, y)


def __getattr__(name: str) -> Any:
    # LocomotionModel and load_default_model live in fwd.analysis.model (they import this module)
    if name in ("LocomotionModel", "load_default_model", "MODEL_FORMAT_VERSION"):
        from fwd.analysis import model

        return getattr(model, name)
    raise AttributeError(name)
