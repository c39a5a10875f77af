"""fesknee: the knee of people with spinal cord injury under functional electrical stimulation.

A subject-specific knee model identified from two cheap experiments, a pendulum test
(:func:`fit_passive`) and a stimulated swinging-leg test (:func:`fit_active`), or from a
whole session of trials with the muscle's fatigue (:func:`fit_session`); then simulated on
the rapier leg (:meth:`Model.simulate`), scored on a trial (:meth:`Model.validate`), or
stepped inside your own simulation (:meth:`Model.step`).

Arrays go in and come out as NumPy arrays; angles are knee angles in degrees (0 with the
shank hanging, extension positive), times in seconds, pulsewidths in microseconds. Bad
input raises ``ValueError`` naming the argument (``OSError`` for a file that cannot be
read); a fit stopped with Ctrl-C raises ``KeyboardInterrupt`` after saving its checkpoint.
"""

from ._fesknee import (
    Model,
    Trial,
    fit_active,
    fit_passive,
    fit_session,
    read_programme,
    read_trial,
)

__all__ = [
    "Model",
    "Trial",
    "fit_active",
    "fit_passive",
    "fit_session",
    "read_programme",
    "read_trial",
]
