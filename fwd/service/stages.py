"""The analysis and motion stages as the configuration asks for them."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from fwd.daemon import PerformanceHook
from fwd.errors import FwdError
from fwd.service.config import AnalysisSettings, MotionSettings, Settings

if TYPE_CHECKING:
    from fwd.analysis.model import LocomotionModel
    from fwd.engines.sender import EngineOutputs
    from fwd.live import LiveStage
    from fwd.motion.world import WorldScale

log = logging.getLogger("fwd.service")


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

    LiveStage.prepare()
    return LiveStage(settings.live.rate_hz, settings.profile.finger_mm, analysis_model(settings.analysis))


def engine_kinds(settings: Settings) -> frozenset[str]:
    """The kinds of message the engine outputs take (none when both are off): the
    characters' for VMC (poses streamed), those and every kind OSC carries for OSC."""
    if not settings.vmc.target and not settings.osc.target:
        return frozenset()
    from fwd.engines.osc_events import CARRIED_KINDS
    from fwd.engines.performers import OBSERVED_KINDS

    return OBSERVED_KINDS | CARRIED_KINDS if settings.osc.target else OBSERVED_KINDS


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


class EngineSink:
    """The daemon's event hook for the engine outputs of the running configuration: built
    again when a reload changes ``[vmc]``, ``[osc]`` or ``[motion]``. ``overrides`` applies
    the command line's targets to every configuration read; ``current`` gives the running
    configuration (the service's, which a reload replaces)."""

    def __init__(self, initial: Settings, overrides: Callable[[Settings], Settings] = lambda s: s) -> None:
        self.overrides = overrides
        self.current: Callable[[], Settings] = lambda: initial
        self._source = initial
        effective = overrides(initial)
        self._key = _engine_key(effective)
        self.outputs = engine_outputs(effective)  # a bad target fails the start, with its message

    def __call__(self, kind: str, device: str, body: dict[str, Any]) -> None:
        settings = self.current()
        if settings is not self._source:
            self._reconfigure(settings)
        if self.outputs is not None:
            self.outputs(kind, device, body)

    def _reconfigure(self, settings: Settings) -> None:
        self._source = settings
        effective = self.overrides(settings)
        key = _engine_key(effective)
        if key == self._key:
            return
        try:
            outputs = engine_outputs(effective)
        except FwdError as exc:  # e.g. a target that does not resolve: keep the running ones
            log.error("reload: VMC/OSC outputs keep their previous targets: %s", exc)
            return
        self.close()
        self.outputs, self._key = outputs, key
        log.info("VMC targets: %s; OSC targets: %s", ", ".join(effective.vmc.target) or "none",
                 ", ".join(effective.osc.target) or "none")

    def close(self) -> None:
        if self.outputs is not None:
            self.outputs.close()
            self.outputs = None


def _engine_key(settings: Settings) -> tuple[Any, ...]:
    return (settings.vmc, settings.osc, settings.motion)
