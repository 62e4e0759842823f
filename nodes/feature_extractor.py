"""feature_extractor: every site's ``sensor_msgs/Imu`` → one ``observation`` (and ``window``) per model window.

Aligns the sites by stamp onto the model's frame clock, low-passes, cuts windows
of D frames every hop, and applies the artifact's PCA, weights and LDA
(:mod:`sparsemocap.pipeline.stream`, :class:`sparsemocap.pipeline.stages.Observer`).
A site that falls behind by more than ``late_s`` of sensor time is reported
(log warning and the latched ``~/status``) and held at its last sample; the
frame clock never shifts.

Parameters
----------
model : str (required)
    Model artifact (``sparsemocap train ... -o model.smc``).
sites : list of str
    Sites in the model's feature order, default the four of ``DEFAULT_SITES``.
imu_topic : str, default "imu"
    Topic per site: ``<site>/<imu_topic>``.
cutoff_hz : float, default 10.0
    Low-pass cut-off, Hz (the training data's; ``sparsemocap.sensors.dataset.DEFAULT_CUTOFF_HZ``).
late_s : float, default 0.25
    Sensor-time lag after which a site is declared missing, s.
max_jump_s : float, default 5.0
    A sample stamped this far after every site's newest is refused (a bad clock); if a site's stamps stay
    off the timeline (ahead, or going back) for 30 samples the clock really moved and alignment restarts.

Samples with non-finite values or impossible stamps are refused and counted (one warning per site and
reason, then every 1000th); they never reach the windows.

Topics: subscribes ``<site>/imu``; publishes ``observation`` (sparsemocap_msgs/Observation),
``window`` (sparsemocap_msgs/SensorWindow, for the baseline decoders) and ``~/status``
(std_msgs/String, latched: which sites are missing).
"""

from __future__ import annotations

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.graph.qos import qos_profile_latched
from sparsemocap.nodes.sim_imu import SENSOR_QOS
from sparsemocap.pipeline.messages import Imu, Observation, SensorWindow, String, header, imu_arrays, stamp_of
from sparsemocap.pipeline.realtime import settle_gc
from sparsemocap.pipeline.stages import Observer
from sparsemocap.pipeline.stream import SiteAligner, WindowStream
from sparsemocap.sensors.dataset import DEFAULT_CUTOFF_HZ
from sparsemocap.sensors.sites import DEFAULT_SITES

__all__ = ["FeatureExtractor", "load_node_model"]


def load_node_model(node: Node, method: str = "ours", name: str = "model"):
    """Load the artifact named by the node's ``model`` parameter, or stop start-up saying why.

    Either one fitted estimator, or the set of methods ``sparsemocap train`` writes
    (then its ``method`` entry is used). ``FILE.smc/<method>.smc``, where FILE.smc is
    such a methods file, is that file's entry: the launch files' ``models:=DIR``
    (``DIR/ours.smc``, ``DIR/knn.smc``, …) then takes a methods file as well as a folder.
    """
    from pathlib import Path

    from sparsemocap.model import ArtifactError, load_model

    fqn = node.get_fully_qualified_name()
    path = node.declare_parameter(name, "", "model artifact path")
    if not path:
        raise ParameterError(f"node '{fqn}': parameter '{name}' (a model artifact path) is required")
    inside = Path(path)
    if not inside.exists() and inside.parent.is_file():  # models:=m.smc → m.smc/ours.smc: m.smc's "ours"
        path, method = str(inside.parent), inside.stem
    try:
        model = load_model(path)
    except ArtifactError as exc:
        hint = ("; in a launch file, pass models:=DIR or models:=FILE (sparsemocap train's output), "
                "or set $SPARSEMOCAP_MODELS"
                if "no such" in str(exc) else "")
        raise ParameterError(f"node '{fqn}': parameter '{name}': {exc}{hint}") from None
    if isinstance(model, dict):
        if method not in model:
            raise ParameterError(f"node '{fqn}': parameter '{name}': {path} holds the methods {sorted(model)}, "
                                 f"not {method!r}")
        model = model[method]
    return model


class FeatureExtractor(Node):
    def __init__(self, options=None):
        super().__init__("feature_extractor", options=options)
        self.model = load_node_model(self)
        self.sites = self.declare_parameter("sites", [s.name for s in DEFAULT_SITES], "sites in feature order")
        imu_topic = self.declare_parameter("imu_topic", "imu", "IMU topic name under each site")
        cutoff = self.declare_parameter("cutoff_hz", float(DEFAULT_CUTOFF_HZ), "low-pass cut-off, Hz")
        late = self.declare_parameter("late_s", 0.25, "sensor-time lag that makes a site missing, s")
        jump = self.declare_parameter("max_jump_s", 5.0, "stamp jump ahead of every site that is refused, s")
        m = self.model
        W = m.pca_.window_shape_[1]
        if len(self.sites) != W:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'sites' has "
                                 f"{len(self.sites)} site(s), the model was trained on {W}")
        self.rate = float(m.clips_.fps)
        try:
            self.aligner = SiteAligner(self.sites, self.rate, late, jump)
        except ValueError as exc:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': {exc}") from None
        self.windows = WindowStream(m.length, m.hop_, self.rate, cutoff, history=m.category_frames)
        self.observer = Observer(m)
        self.obs_pub = self.create_publisher(Observation, "observation", 100)
        self.win_pub = self.create_publisher(SensorWindow, "window", 100)
        self.status_pub = self.create_publisher(String, "~/status", qos_profile_latched)
        self._missing: set[str] = set()
        self.status_pub.publish(String(data="waiting for " + ", ".join(self.sites)))
        for s in self.sites:
            self.create_subscription(Imu, f"{s}/{imu_topic}", lambda msg, s=s: self.on_imu(s, msg), SENSOR_QOS)
        settle_gc()  # the loaded model is never traced by a collection again (full ones took ~100 ms)

    def on_imu(self, site: str, msg) -> None:
        accel, gyro = imu_arrays(msg)
        stamp = stamp_of(msg)
        resyncs, started = self.aligner.resyncs, self.aligner.origin_ns is not None
        frames = self.aligner.push(site, stamp, accel, gyro)
        if self.aligner.last_rejection is not None:
            self._report_rejected(*self.aligner.last_rejection)
            return
        if self.aligner.resyncs != resyncs:
            self.get_logger().warning("site '%s': its stamps moved for good (%d samples off the timeline): "
                                      "alignment restarted on the new timeline", site, self.aligner.resync_after)
        if self.aligner.origin_ns is None:
            self._report_silent(stamp)
        elif not started or self.aligner.missing != self._missing:  # every site has spoken, or the set changed
            self._report(set(self.aligner.missing))
        if frames is None:
            return
        for w in self.windows.push(frames):
            o = self.observer.observe(w.data, w.gyro_history)
            live = [s for s in self.sites if s not in w.missing]
            self.obs_pub.publish(Observation(header=header(w.stamp_ns), cluster=o.cluster,
                                             cluster_scores=o.cluster_scores, features=o.features, sites=live,
                                             limb_variation=o.limb_variation, still=o.still,
                                             sensed_dheading=o.sensed_dheading))
            self.win_pub.publish(SensorWindow(header=header(w.stamp_ns), index=w.index, frames=len(w.data),
                                              rate=self.rate, sites=list(self.sites), data=w.data.ravel(),
                                              missing=list(w.missing)))

    def _report_rejected(self, site: str, reason: str) -> None:
        n = self.aligner.rejected[site][reason]
        if n == 1 or n % 1000 == 0:
            why = reason + (" (a NaN, or a field its covariance marks as not measured: no MotionPlus?)"
                            if reason == "non-finite" else "")
            self.get_logger().warning("site '%s': refused %d sample(s) so far: %s", site, n, why)

    def _report_silent(self, stamp: int) -> None:
        """Before the first frame: say (once) which sites have not spoken after ``late_s`` of sensor time."""
        heard = {s: self.aligner.first_ns(s) for s in self.sites}
        first = min(t for t in heard.values() if t is not None)
        silent = sorted(s for s, t in heard.items() if t is None)
        if silent and stamp - first > self.aligner.late_s * 1e9 and not getattr(self, "_silent_reported", False):
            self._silent_reported = True
            self.get_logger().warning("no samples from %s yet: frames start once every site has spoken",
                                      ", ".join(silent))
            self.status_pub.publish(String(data="waiting for " + ", ".join(silent)))

    def _report(self, missing: set[str]) -> None:
        gone, back = missing - self._missing, self._missing - missing
        for s in sorted(gone):
            self.get_logger().warning("site '%s' is late by more than %.3g s of sensor time: holding its last "
                                      "sample (frame clock unchanged)", s, self.aligner.late_s)
        for s in sorted(back):
            self.get_logger().info("site '%s' is back", s)
        self._missing = missing
        self.status_pub.publish(String(data=("missing: " + ", ".join(sorted(missing))) if missing else "ok"))
