"""Wall Climb speed: seconds per 60 s episode, agent-steps/s, and what each MuJoCo choice buys.

    python bench/bench_wall_climb.py [--worlds 32] [--episodes 3] [--repeats 300] [--quick]

Part 1 runs the real loop (SwarmSim + observations + the designed policy, 20 blimps, 600 control
steps) for v0 (frictionless) and v1 (sliding friction) side by side, for B = 1 and a batch, with 1
and 2 physics threads, at physics_dt 0.02 and 0.05 s. It prints
wall-clock and CPU seconds per 60 s episode, the best of several batches: on a shared machine the
CPU time (all threads) is the steadier measure of cost per core. Physics timings are the best of
5 blocks of calls.

Part 2 times the physics choices alone from a mid-episode state (20 blimps gathered at the wall,
where contacts make the physics most expensive), per control step of one world:
physics step size, ultrasound by one ray cast per control step vs rangefinder sensors (on every
substep or only the last), and stepping B worlds with a Python loop over MjData, mujoco.rollout or
mujoco.batch with 1 or 2 threads.

Part 3 is where v1's time goes, for the paper-preset budget: a CPU-time profile of the full loop
(B worlds, 1 thread: physics, ultrasound rays, k-tants, policy), the CPU time per 60 s episode
that the physics alone costs and what that makes of the paper preset's 15,300 training episodes
on 2 cores, MuJoCo's own stage timers for one control step of the crowd at the wall, and the
constraint solver's iteration counts there (what solver settings could save).
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from mujoco import batch as mj_batch
from mujoco import rollout as mj_rollout

from baselines.wall_climb import wall_climb
from swarm_envs.core.mujoco_backend import Ultrasound, scene_xml
from swarm_envs.core.sim import SwarmSim
from swarm_envs.tasks.wall_climb import V1_FRICTION, WallClimbTask, WallClimbV1Task

N_AGENTS = 20
# the whole integration state (warmstart included), so every timed step starts alike
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


def run_episodes(task: WallClimbTask, n_worlds: int, episodes: int) -> tuple[float, float]:
    """Best (wall, CPU) seconds per 60 s episode of the designed policy over ``episodes`` batches
    of B = n_worlds worlds in lockstep (other jobs on the machine only ever add time)."""
    sim = SwarmSim(task, n_worlds)
    wall = cpu = np.inf
    for e in range(episodes):
        obs = sim.reset(range(e * n_worlds, (e + 1) * n_worlds))
        start, start_cpu = time.perf_counter(), time.process_time()
        while not sim.done.all():
            actions = wall_climb(obs.reshape(-1, task.k)).reshape(n_worlds, task.n_agents, 2)
            obs = sim.step(actions)
        wall = min(wall, (time.perf_counter() - start) / n_worlds)
        cpu = min(cpu, (time.process_time() - start_cpu) / n_worlds)
    return wall, cpu


def part1(worlds: int, episodes: int) -> None:
    print(f"== full loop, designed policy, {N_AGENTS} blimps, 600 control steps per episode ==")
    print(
        f"{'version':>7} {'physics_dt':>10} {'B':>4} {'threads':>7} {'wall s/ep':>10} "
        f"{'CPU s/ep':>9} {'agent-steps/s':>14}"
    )
    for physics_dt in (0.02, 0.05):
        for n_worlds, threads in ((1, 1), (worlds, 1), (worlds, 2)):
            for version, task_class in (("v0", WallClimbTask), ("v1", WallClimbV1Task)):
                task = task_class(physics_dt=physics_dt, physics_threads=threads)
                run_episodes(task, n_worlds, 1)  # warm-up (imports, caches)
                repeats = episodes if n_worlds > 1 else 4 * episodes
                wall, cpu = run_episodes(task, n_worlds, repeats)
                steps_per_s = task.episode_steps * task.n_agents / wall
                print(
                    f"{version:>7} {physics_dt:>10g} {n_worlds:>4} {threads:>7} {wall:>10.3f} "
                    f"{cpu:>9.3f} {steps_per_s:>14,.0f}",
                    flush=True,
                )


def gathered_state(physics_dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """qpos, qvel and ctrl of one world after 15 s of the designed policy (a crowd at the wall)."""
    task = WallClimbTask(physics_dt=physics_dt, physics_threads=1)
    sim = SwarmSim(task, 1)
    obs = sim.reset([0])
    for _ in range(150):
        obs = sim.step(wall_climb(obs.reshape(-1, task.k)).reshape(1, task.n_agents, 2))
    backend = sim.backend
    return backend._qpos[0].copy(), backend._qvel[0].copy(), backend._ctrl[0].copy()


def timed(fn, repeats: int, blocks: int = 5) -> float:
    """Microseconds per call: the best of ``blocks`` blocks (other jobs only ever add time)."""
    fn()
    per_block = max(1, repeats // blocks)
    best = np.inf
    for _ in range(blocks):
        start = time.perf_counter()
        for _ in range(per_block):
            fn()
        best = min(best, (time.perf_counter() - start) / per_block)
    return best * 1e6


def part2(worlds: int, repeats: int) -> None:
    robot = WallClimbTask().robot
    wall = [((0.0, 0.0, 1.5), (0.1, 12.0, 1.5))]
    from swarm_envs.core.mujoco_backend import Cage

    cage = Cage()
    sensor = Ultrasound()
    print("\n== physics choices, per control step (0.1 s) of one world, 20 blimps at the wall ==")

    # physics step size, frictionless (v0) and with v1's friction
    for friction in (None, V1_FRICTION):
        for physics_dt in (0.01, 0.02, 0.05):
            xml = scene_xml(N_AGENTS, robot, cage, wall, physics_dt, friction=friction)
            model = mujoco.MjModel.from_xml_string(xml)
            data = mujoco.MjData(model)
            data.qpos[:], data.qvel[:], data.ctrl[:] = gathered_state(physics_dt)
            substeps = round(0.1 / physics_dt)
            snapshot = _snapshot(model, data)

            def control_step(model=model, data=data, substeps=substeps, snapshot=snapshot):
                mujoco.mj_setState(model, data, snapshot, INTEGRATION)
                mujoco.mj_step(model, data, substeps)

            us = timed(control_step, repeats)
            label = "v0" if friction is None else f"v1 (mu {friction:g})"
            print(
                f"{label:12s} physics_dt {physics_dt:<5g} ({substeps:2d} substeps, "
                f"mj_step(m, d, n)): {us:7.1f} us  ({us / substeps:.1f} us per substep)",
                flush=True,
            )

    # ultrasound
    physics_dt = 0.02
    substeps = 5
    qpos, qvel, ctrl = gathered_state(physics_dt)
    with_sensors = mujoco.MjModel.from_xml_string(
        scene_xml(N_AGENTS, robot, cage, wall, physics_dt, rangefinders=sensor)
    )
    data = mujoco.MjData(with_sensors)
    data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
    snapshot = _snapshot(with_sensors, data)
    sensor_flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

    def sensors_every_substep():
        mujoco.mj_setState(with_sensors, data, snapshot, INTEGRATION)
        with_sensors.opt.disableflags &= ~sensor_flag
        mujoco.mj_step(with_sensors, data, substeps)

    def sensors_last_substep():
        mujoco.mj_setState(with_sensors, data, snapshot, INTEGRATION)
        with_sensors.opt.disableflags |= sensor_flag
        mujoco.mj_step(with_sensors, data, substeps - 1)
        with_sensors.opt.disableflags &= ~sensor_flag
        mujoco.mj_step(with_sensors, data, 1)  # readings of the state before this substep

    def no_sensors():
        mujoco.mj_setState(with_sensors, data, snapshot, INTEGRATION)
        with_sensors.opt.disableflags |= sensor_flag
        mujoco.mj_step(with_sensors, data, substeps)

    base = timed(no_sensors, repeats)
    every = timed(sensors_every_substep, repeats)
    last = timed(sensors_last_substep, repeats)
    with_sensors.opt.disableflags &= ~sensor_flag

    task = WallClimbTask(physics_dt=physics_dt, physics_threads=1)
    backend = task.make_backend(1)
    backend.reset(qpos.reshape(1, N_AGENTS, 3), np.zeros((1, N_AGENTS)))
    raw_ray = timed(backend.cast_ultrasound, repeats)
    origins, directions = backend.ultrasound_rays()
    starts = np.repeat(origins, sensor.rays, axis=1)
    flat_dirs = directions.reshape(1, -1, 3)
    exclude = backend._ray_exclude

    def public_ray():
        backend.batch.ray(starts, flat_dirs, bodyexclude=exclude)

    public = timed(public_ray, repeats)
    print(f"physics without ultrasound ({substeps} substeps):          {base:7.1f} us")
    print(
        f"+ rangefinders on every substep ({sensor.rays} per blimp):      {every - base:+7.1f} us"
    )
    print(f"+ rangefinders on the last substep only (one substep stale): {last - base:+7.1f} us")
    print(f"+ Batch.ray once per control step, public wrapper:      {public:+7.1f} us")
    print(
        f"+ Batch.ray once per control step, preallocated (used):  {raw_ray:+7.1f} us", flush=True
    )

    # stepping B worlds
    model = backend.model
    print(f"\n== stepping B = {worlds} worlds one control step ({substeps} substeps), per world ==")
    datas = [mujoco.MjData(model) for _ in range(worlds)]
    for d in datas:
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
    snapshot = _snapshot(model, datas[0])

    def python_loop():
        for d in datas:
            mujoco.mj_setState(model, d, snapshot, INTEGRATION)
            mujoco.mj_step(model, d, substeps)

    loop = timed(python_loop, max(1, repeats // worlds)) / worlds
    print(f"Python loop over MjData, mj_step(m, d, {substeps}):  {loop:7.1f} us")
    full_physics = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_setState(model, datas[0], snapshot, INTEGRATION)
    mujoco.mj_getState(model, datas[0], full_physics, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    states = np.tile(full_physics, (worlds, 1))
    warmstarts = np.tile(datas[0].qacc_warmstart, (worlds, 1))
    controls = np.tile(ctrl, (worlds, substeps, 1))
    for threads in (1, 2):
        with mj_rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
            rollout_datas = [mujoco.MjData(model) for _ in range(max(1, threads))]

            def rollout_step(pool=pool, rollout_datas=rollout_datas):
                pool.rollout(model, rollout_datas, states, controls, initial_warmstart=warmstarts)

            us = timed(rollout_step, max(1, repeats // worlds)) / worlds
        print(f"mujoco.rollout, {threads} thread(s) (records every substep): {us:7.1f} us")
    for threads in (1, 2):
        batch = mj_batch.Batch(model, nsim=worlds, nthread=threads)
        batch.bind("qpos")[:] = qpos
        batch.bind("qvel")[:] = qvel
        batch.bind("ctrl")[:] = ctrl
        rows = batch.state.copy()

        def batch_step(batch=batch, rows=rows):
            batch.state[:] = rows
            batch.step(nstep=substeps)

        us = timed(batch_step, max(1, repeats // worlds)) / worlds
        print(
            f"mujoco.batch, {threads} thread(s) (used):                  {us:7.1f} us", flush=True
        )


def _snapshot(model, data, spec=INTEGRATION) -> np.ndarray:
    """The state after one step from the current one (so the solver warmstart is a real one)."""
    mujoco.mj_step(model, data)
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state


def part3(worlds: int, episodes: int) -> None:
    import cProfile
    import pstats

    print(f"\n== where v1's time goes: full loop, B = {worlds}, 1 thread, CPU time ==")
    task = WallClimbV1Task(physics_threads=1)
    run_episodes(task, worlds, 1)
    profile = cProfile.Profile(time.process_time)
    profile.enable()
    run_episodes(task, worlds, episodes)
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = sum(entry[2] for entry in stats.values())  # tottime over every function
    n_episodes = worlds * episodes
    parts = (
        ("physics (Batch.step)", "<built-in method mujoco._batch.step>"),
        ("ultrasound (Batch.ray)", "<built-in method mujoco._batch.ray>"),
        ("k-tants", "ktant"),
    )
    for label, function in parts:
        seconds = sum(e[2] for (_, _, fn), e in stats.items() if fn == function)
        print(f"{label:24s} {seconds / n_episodes:.4f} CPU-s per episode ({seconds / total:.0%})")
        if function.endswith("step>"):
            budget = 15_300 * seconds / n_episodes
            print(
                f"  x 15,300 paper-preset episodes = {budget:.0f} CPU-s = {budget / 120:.1f} min on 2 cores"
            )
    print(f"{'all':24s} {total / n_episodes:.4f} CPU-s per episode")

    robot, wall = task.robot, [((0.0, 0.0, 1.5), (0.1, 12.0, 1.5))]
    from swarm_envs.core.mujoco_backend import Cage

    model = mujoco.MjModel.from_xml_string(
        scene_xml(N_AGENTS, robot, Cage(), wall, 0.05, friction=V1_FRICTION)
    )
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.ctrl[:] = gathered_state(0.05)
    snapshot = _snapshot(model, data)
    repeats = 2000
    start = time.process_time()
    for _ in range(repeats):
        mujoco.mj_setState(model, data, snapshot, INTEGRATION)
        mujoco.mj_step(model, data, 2)
    cpu_us = (time.process_time() - start) / repeats * 1e6
    print(
        f"crowd at the wall: {cpu_us:.1f} CPU-us per control step (2 substeps); "
        f"{data.ncon} contacts, solver iterations {data.solver_niter[0]} "
        f"(of {model.opt.iterations} allowed, tolerance {model.opt.tolerance:g})"
    )
    names = sorted(
        n for n in dir(mujoco.mjtTimer) if n.startswith("mjTIMER_") and "NTIMER" not in n
    )
    timers = {n: data.timer[int(getattr(mujoco.mjtTimer, n))].duration for n in names}
    step = timers["mjTIMER_STEP"] or 1.0
    parts = ("POS_COLLISION", "POS_MAKE", "POS_KINEMATICS", "VELOCITY", "ACTUATION", "CONSTRAINT")
    print("  MuJoCo stage timers (share of mj_step): " + ", ".join(
        f"{p.lower()} {timers['mjTIMER_' + p] / step:.0%}" for p in parts))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=32, help="batch size B")
    parser.add_argument("--episodes", type=int, default=3, help="batches per measurement")
    parser.add_argument("--repeats", type=int, default=300, help="calls per physics timing")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = parser.parse_args()
    if args.quick:
        args.worlds, args.episodes, args.repeats = 4, 1, 20
    print(
        f"machine: {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f} "
        "(other jobs on a shared machine make these figures noisy)"
    )
    part1(args.worlds, args.episodes)
    part2(args.worlds, args.repeats)
    part3(args.worlds, args.episodes)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
