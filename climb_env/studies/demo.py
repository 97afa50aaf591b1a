"""The expert's episode as pictures: ``python -m climb_env demo`` plays it and writes a GIF."""

from __future__ import annotations

from climb_env.env import TwoWallClimbEnv


def play_expert(env: TwoWallClimbEnv, seed: int = 0, every: int | None = None) -> tuple[list, int, dict]:
    """Play the expert from ``env.reset(seed=seed)`` to the end of the episode, rendering one frame
    (a PIL image; ``env`` in ``"rgb_array"`` mode) every ``every`` steps (None: no frames).

    Returns the frames, the number of steps and the last ``info``.
    """
    from PIL import Image

    _, info = env.reset(seed=seed)
    frames, steps, done = [], 0, False
    while not done:
        if every and steps % every == 0:
            frames.append(Image.fromarray(env.render()))
        _, _, terminated, truncated, info = env.step(env.expert_action())
        done = terminated or truncated
        steps += 1
    return frames, steps, info


def save_gif(frames: list, path, frame_time: float) -> None:
    """Write ``frames`` (PIL images) as a looping GIF, each shown ``frame_time`` [s]."""
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(round(1000 * frame_time)),
                   loop=0)
