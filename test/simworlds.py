"""World descriptions and a progress callback shared by the simulator tests."""

# A box in the robot's straight path, 1.1 m ahead of its start.
BOX_AHEAD = dict(
    name='box_ahead', size_m=[5.0, 4.0],
    floor=dict(texture='terrazzo', seed=3, color=[0.6, 0.55, 0.5]),
    ambient=0.35, lights=[dict(pos=[0, 0, 2.8], diffuse=0.6)],
    obstacles=[dict(type='box', pos=[-0.9, 0.0], size=[0.4, 0.4, 0.5], yaw_deg=10,
                    texture='print', seed=5, color=[0.7, 0.6, 0.4])],
    robot=dict(start=[-2.0, 0.0, 0.0]))


def ctrl_c_at(n_frames: int):
    """Make a drive's progress callback that raises KeyboardInterrupt (Ctrl-C).

    It raises at frame ``n_frames``.
    """
    calls = []

    def progress(t_s, report):
        calls.append(t_s)
        if len(calls) == n_frames:
            raise KeyboardInterrupt
    return progress
