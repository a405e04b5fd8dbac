"""The robot model with the joints that stay still over a batch locked.

Over one cycle's 0.72 s most upper-body joints hold their angles (all of them while the
posture does not change). The multibody ZMP and the CoM of such a batch are those of the
model with these joints locked at their angles (pinocchio's ``buildReducedModel`` merges
each locked body into its parent): the same dynamics to rounding, for much less work (on
JVRC-1, with the 32 upper-body joints locked, one RNEA takes 1.8 us instead of 6.7 us and
one CoM 0.74 us instead of 1.75 us). A joint counts as still if its angle is the same in
every configuration of the batch, and its velocity and acceleration are zero where given.
The locked models are built on first use (about 1 ms) and the last few are kept; the cache
and each model's data are not guarded by a lock: one thread per setup (processes are fine).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from shortcycle.kernel_arrays import plain

Array = NDArray[np.float64]

#: Locked models kept (one per set of still joints and their angles).
KEPT_MODELS = 8


@dataclass(frozen=True)
class LockedModel:
    """A model with some joints locked, and where its coordinates are in the full model's.

    Attributes:
        model: The reduced model.
        data: Its data.
        pool: Its model pool (for pinocchio's batched algorithms).
        q_index: Columns of the full configuration kept, in the reduced order, shape (nq_r,).
        v_index: Columns of the full velocity kept, shape (nv_r,).
    """

    model: pin.Model
    data: pin.Data
    pool: pin.ModelPool
    q_index: NDArray[np.int_]
    v_index: NDArray[np.int_]


@njit(cache=True)
def _still(q, columns, out):
    """``out[j]``: whether column ``columns[j]`` of ``q`` is the same in every row."""
    for j in range(columns.shape[0]):
        c = columns[j]
        first = q[0, c]
        same = True
        for k in range(1, q.shape[0]):
            if q[k, c] != first:
                same = False
                break
        out[j] = same


class StillJoints:
    """Locked models of ``model`` for batches of configurations.

    Args:
        model: The full model.
        candidates: Names of the one-degree-of-freedom joints that may be locked.
        threads: Threads of the model pools.
    """

    def __init__(self, model: pin.Model, candidates: tuple[str, ...], threads: int = 1) -> None:
        self.model = model
        self.threads = threads
        all_ids = [model.getJointId(name) for name in candidates]
        kept = [
            i
            for i, j in enumerate(all_ids)
            if j < model.njoints and model.joints[j].nq == 1 and model.joints[j].nv == 1
        ]
        ids = [all_ids[i] for i in kept]
        self._kept = np.array(kept, dtype=np.int64)
        self._ids = np.array(ids, dtype=np.int64)
        self._q = np.array([model.joints[j].idx_q for j in ids], dtype=np.int64)
        self._v = np.array([model.joints[j].idx_v for j in ids], dtype=np.int64)
        self._models: OrderedDict[tuple[bytes, bytes], LockedModel] = OrderedDict()
        # the real-time thread worker and the loop continuing the plan may ask at once (each
        # pinocchio call on a locked model is whole under the interpreter's lock; this is not)
        self._lock = threading.Lock()

    def for_batch(self, q: Array, v: Array | None = None, a: Array | None = None) -> LockedModel:
        """The model with the joints locked that are still over the configurations ``q``
        (m, nq) and, if given, have zero velocity ``v`` and acceleration ``a`` (m, nv)."""
        still = np.empty(self._q.shape[0], dtype=np.bool_)
        _still(plain(q), self._q, still)
        for rates in (v, a):
            if rates is not None:
                still &= np.all(rates[:, self._v] == 0.0, axis=0)
        return self._get(still, q[0, self._q[still]], q[0])

    def for_angles(self, angles: Array, q_reference: Array) -> LockedModel:
        """The model with the joints locked whose angles are the same in every row of
        ``angles`` (m, n_candidates: the candidates' angles, in the order given to the
        constructor) — valid for any configuration batch whose candidate angles are rows of
        ``angles``; ``q_reference`` (nq,) has those of the first row."""
        angles = np.asarray(angles, dtype=np.float64).take(self._kept, axis=1)  # a new C-ordered array
        still = np.empty(self._q.shape[0], dtype=np.bool_)
        _still(angles, np.arange(self._q.shape[0]), still)
        return self._get(still, angles[0, still], q_reference)

    def _get(self, still: NDArray[np.bool_], values: Array, q_reference: Array) -> LockedModel:
        """The locked model of the candidates ``still`` at ``values``, built if new."""
        key = (still.tobytes(), values.tobytes())
        with self._lock:
            locked = self._models.get(key)
            if locked is None:
                locked = self._build(still, q_reference)
                self._models[key] = locked
                while len(self._models) > KEPT_MODELS:
                    self._models.popitem(last=False)
            else:
                self._models.move_to_end(key)
            return locked

    def _build(self, still: NDArray[np.bool_], q_reference: Array) -> LockedModel:
        """The model with the candidates ``still`` locked at their angles in ``q_reference``."""
        locked_ids = set(int(j) for j in self._ids[still])
        reduced = pin.buildReducedModel(self.model, sorted(locked_ids), q_reference)
        kept = [self.model.joints[j] for j in range(1, self.model.njoints) if j not in locked_ids]
        q_index = np.array([i for j in kept for i in range(j.idx_q, j.idx_q + j.nq)], dtype=np.int64)
        v_index = np.array([i for j in kept for i in range(j.idx_v, j.idx_v + j.nv)], dtype=np.int64)
        assert q_index.shape[0] == reduced.nq and v_index.shape[0] == reduced.nv
        return LockedModel(
            reduced, reduced.createData(), pin.ModelPool(reduced, self.threads), q_index, v_index
        )
