"""Conversions between the core dataclasses and the wire/JSON schema models."""

from __future__ import annotations

import numpy as np

from placectl.dmp.dmp import DmpSegment, DmpSequence
from placectl.schemas.dmp import DmpSegmentModel, DmpSequenceModel


def sequence_to_model(seq: DmpSequence) -> DmpSequenceModel:
    return DmpSequenceModel(
        dofs=list(seq.dofs),
        units=list(seq.units),
        frame=seq.frame,
        dt_s=seq.dt_s,
        start_velocity=seq.start_vel,
        segments=[
            DmpSegmentModel(
                start_s=s.start_s,
                end_s=s.end_s,
                tau_s=s.tau_s,
                x0=s.x0,
                goal=s.goal,
                weights=s.weights,
                centers=s.centers,
                widths=s.widths,
                K=s.K,
                D=s.D,
                alpha=s.alpha,
            )
            for s in seq.segments
        ],
        fit_method=seq.fit_method,
        source_sha256=seq.source_sha256,
    )


def sequence_from_model(model: DmpSequenceModel) -> DmpSequence:
    segments = tuple(
        DmpSegment(
            m.start_s,
            m.end_s,
            m.tau_s,
            np.asarray(m.x0),
            np.asarray(m.goal),
            np.asarray(m.weights),
            np.asarray(m.centers),
            np.asarray(m.widths),
            m.K,
            m.D,
            m.alpha,
        )
        for m in model.segments
    )
    return DmpSequence(
        segments=segments,
        start_pos=segments[0].x0.copy(),
        start_vel=np.asarray(model.start_velocity),
        dt_s=model.dt_s,
        dofs=tuple(model.dofs),
        units=tuple(model.units),
        frame=model.frame,
        fit_method=model.fit_method,
        source_sha256=model.source_sha256,
    )
