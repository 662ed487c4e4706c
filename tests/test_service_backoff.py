"""The reconnect policy."""

from __future__ import annotations

import random

import pytest

from fwd.service.backoff import Backoff


def test_delays_double_up_to_the_cap() -> None:
    backoff = Backoff(initial=0.5, maximum=4.0, jitter=0.0)
    assert [backoff.delay(n) for n in range(1, 7)] == [0.5, 1.0, 2.0, 4.0, 4.0, 4.0]


def test_failure_schedules_the_retry_and_success_resets() -> None:
    backoff = Backoff(initial=1.0, maximum=8.0, jitter=0.0)
    assert backoff.due(0.0)
    assert backoff.failed(10.0) == 11.0
    assert not backoff.due(10.9)
    assert backoff.due(11.0)
    assert backoff.failed(11.0) == 13.0
    backoff.succeeded()
    assert backoff.failures == 0 and backoff.due(11.5)
    assert backoff.failed(20.0) == 21.0


def test_jitter_stays_within_its_fraction_and_differs_between_devices() -> None:
    a = Backoff(initial=1.0, jitter=0.2, rng=random.Random(1))
    b = Backoff(initial=1.0, jitter=0.2, rng=random.Random(2))
    ta, tb = a.failed(0.0), b.failed(0.0)
    assert 0.8 <= ta <= 1.2 and 0.8 <= tb <= 1.2
    assert ta != tb


def test_bad_parameters() -> None:
    with pytest.raises(ValueError):
        Backoff(initial=0.0)
    with pytest.raises(ValueError):
        Backoff(initial=5.0, maximum=1.0)
    with pytest.raises(ValueError):
        Backoff(jitter=1.5)
