"""What the harness's figures and tables say of themselves (issue 29, item 8)."""

from __future__ import annotations

from softbody.bench import plot, report


def test_a_negative_copy_cost_is_marked_as_noise_and_the_caption_says_why():
    assert report._extra_ms(-0.0002) == "-0.200 (noise)"
    assert report._extra_ms(0.0012) == "1.200"
    assert report._extra_ms(None) == "–"
    assert "negative cost" in report.CAPTION["graphics"]
    assert "not a saving" in report.CAPTION["graphics"]


def test_criterions_crosses_say_their_thread_count():
    one = plot.native_label({"backend": "cpu-native", "threads": 1})
    assert one.count("thread") == 1 and "1 thread" in one
    assert "8 threads" in plot.native_label({"backend": "cpu-native", "threads": 8})
    unknown = plot.native_label({"backend": "cpu-native", "threads": None})
    assert "thread count not in its id" in unknown
    assert "thread count in the legend" in report.CAPTION["cpu"]
