"""The wall between the robot and the world: in the episode diagram, no system of the robot (the
selector, the executor) reads a ground-truth port of the station; the referee does."""

from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.episode import build_episode
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.station.build import referee_ports


def _feeds(episode):
    """(reading system, its input port) -> (writing system, its output port), by name."""
    diagram = episode.diagram
    out = {}
    for (dst, dst_port), (src, src_port) in diagram.connection_map().items():
        out[(dst.get_name(), dst.get_input_port(dst_port).get_name())] = (
            src.get_name(),
            src.get_output_port(src_port).get_name(),
        )
    return out


def test_no_robot_system_reads_ground_truth():
    scenario = load_scenario(default_scenario_path())
    episode = build_episode(scenario, None, SelectorConfig(budget_s=None, budget_evals=1))
    feeds = _feeds(episode)
    station = episode.station.diagram.get_name()
    forbidden = set(referee_ports(scenario.camera.name))
    robot = {episode.selector.get_name(), episode.executor.get_name()}
    read = {port for (dst, _), (src, port) in feeds.items() if dst in robot and src == station}
    assert read, "the robot reads nothing from the station?"
    assert not read & forbidden, read & forbidden
    assert read <= {"tof.depth_image", "tof.X_WC"} | {f"{arm.hand}.state" for arm in scenario.arms}
    assert feeds[(episode.referee.get_name(), "body_poses")] == (station, "body_poses")
