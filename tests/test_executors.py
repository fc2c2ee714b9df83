"""Executors: the same scenes come back wherever they run; a failing scene stops the run, named."""

import pytest

from lvs6d.executors import (InlineExecutor, LocalExecutor, SceneFailed, build_executor,
                             report_pair)


def _square(i: int) -> int:
    report_pair()
    report_pair()
    return i * i


def _fail_on_two(i: int) -> int:
    if i == 2:
        raise ValueError("boom")
    return i


@pytest.mark.parametrize("ex", [InlineExecutor(), LocalExecutor(workers=2)], ids=["inline", "local2"])
def test_map_scenes_returns_every_scene_and_counts_pairs(ex):
    ticks = []
    out = dict(ex.map_scenes(_square, [0, 1, 2, 3, 4], on_pair=lambda: ticks.append(1)))
    assert out == {i: i * i for i in range(5)}
    assert len(ticks) == 10


@pytest.mark.parametrize("ex", [InlineExecutor(), LocalExecutor(workers=2)], ids=["inline", "local2"])
def test_failing_scene_is_named_and_stops_the_run(ex):
    got = []
    with pytest.raises(SceneFailed, match=r"scene 000002: ValueError: boom"):
        for i, r in ex.map_scenes(_fail_on_two, range(40)):
            got.append(i)
    assert 2 not in got and len(got) < 40  # the scenes not started were cancelled


def test_build_executor():
    assert isinstance(build_executor("local", workers=1), InlineExecutor)
    ex = build_executor("local", workers=3)
    assert isinstance(ex, LocalExecutor) and ex.workers == 3
    with pytest.raises(ValueError, match="--workers"):
        build_executor("local", workers=0)
    with pytest.raises(ValueError, match="--address"):
        build_executor("local", workers=2, address="ray://x:10001")
    with pytest.raises(ValueError, match="--executor"):
        build_executor("dask")
    with pytest.raises(ValueError, match="start_method"):
        LocalExecutor(workers=2, start_method="fork")


def test_ray_executor_names_the_extra_when_missing():
    # ray is optional; without it the message must say what to install.
    try:
        import ray  # noqa: F401
        pytest.skip("ray installed")
    except ModuleNotFoundError:
        pass
    with pytest.raises(RuntimeError, match=r"lvs6d\[ray\].*'ray' extra"):
        build_executor("ray", workers=2)
