"""The analysis and motion stages as the configuration asks for them."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fwd.daemon import PerformanceHook
from fwd.service.config import AnalysisSettings, MotionSettings, Settings

if TYPE_CHECKING:
    from fwd.analysis.model import LocomotionModel
    from fwd.engines.sender import EngineOutputs
    from fwd.live import LiveStage
    from fwd.motion.world import WorldScale


def analysis_model(analysis: AnalysisSettings) -> LocomotionModel | None:
    """The configured model; None means the shipped one as it is.

    ``classifier`` refits the model's own training data (its stored feature vectors) with
    another classifier, so every classifier of the paper is one setting away.
    """
    if analysis.model is None and analysis.classifier is None:
        return None
    from fwd.analysis.model import LocomotionModel, load_default_model

    model = LocomotionModel.load(analysis.model) if analysis.model is not None else load_default_model()
    if analysis.classifier is None or analysis.classifier == model.classifier:
        return model
    if model.features_ is None or model.labels_ is None:
        return model
    refit = LocomotionModel(
        classifier=analysis.classifier, variant=model.variant,
        source=f"{model.source or 'model'} refit with {analysis.classifier}",
    )
    return refit.fit(model.features_, list(model.labels_), model.subjects_)


def performance_hook(settings: Settings, finger_mm: float | None = None) -> PerformanceHook:
    """Analyse (and animate) each ended performance in place; ``finger_mm`` overrides the profile."""
    from fwd.analyzing import make_analyzer

    finger = finger_mm if finger_mm is not None else settings.profile.finger_mm
    return make_analyzer(finger, model=analysis_model(settings.analysis), animate=settings.motion.animate,
                         world=world_scale(settings.motion))


def world_scale(motion: MotionSettings) -> WorldScale:
    """The configured table-to-world mapping of everything engines read."""
    from fwd.motion.world import WorldScale

    return WorldScale(motion.scale, motion.human_leg_m, motion.origin_mm)


def live_stage(settings: Settings) -> LiveStage | None:
    """The live characters' pose stream at ``[live] rate_hz`` (None when it is 0)."""
    if settings.live.rate_hz <= 0:
        return None
    from fwd.live import LiveStage

    return LiveStage(settings.live.rate_hz, settings.profile.finger_mm, analysis_model(settings.analysis))


def engine_outputs(settings: Settings) -> EngineOutputs | None:
    """The VMC and OSC senders the configuration asks for (None when both are off)."""
    if not settings.vmc.target and not settings.osc.target:
        return None
    from fwd.engines.performers import Performers
    from fwd.engines.sender import EngineOutputs, UdpSender

    performers = Performers(world_scale(settings.motion), settings.vmc.performer, settings.vmc.device)
    vmc = UdpSender(settings.vmc.target, "VMC") if settings.vmc.target else None
    osc = UdpSender(settings.osc.target, "OSC") if settings.osc.target else None
    return EngineOutputs(performers, vmc, osc)
