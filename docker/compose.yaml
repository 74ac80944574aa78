# The cell as containers, on the host's network (network_mode: host), so that all traffic stays on
# 127.0.0.1 and the gateway's per-block write allowlists work as on loopback (the service writes from
# 127.0.0.2, the PLC from 127.0.0.3: their defaults). The same commands as `spader cell`, plus the task
# runner (`spader cell --attach`) that commands Fig. 17's move and writes the report into the shared
# out/ volume. The task runner starts the operator's and the PLC's scenario clock once the service is up, by
# writing it to /out/t0 (simulator/start.py). `make compose` sets SPADER_TOKEN.
name: spader-cell

x-image: &image
  build:
    context: ..
    dockerfile: docker/Dockerfile
    network: host
  image: spader-cell:0.1
  network_mode: host

# No health checks: each is a process the engine starts in the container, every interval for the whole run (this
# engine, 20.10, has no start_interval), and three a second took the CPU the cell needs: the arm's measured
# response grew, and T_r with it (0.12 to 0.18 s against 0.04 to 0.08 s without them). The start order needs no
# gate: the PLC and the service reconnect to the gateway until it answers, the task runner waits until the service
# is connected and knows the arm, and the operator's stream waits for the clock the task runner then starts.
x-out: &out
  volumes:
    - "${SPADER_OUT:-../out/compose}:/out"

services:
  gateway:
    <<: *image
    command: ["gateway", "--port", "5020"]

  plc:
    <<: [*image, *out]
    command: ["plc", "--gateway-port", "5020", "--scenario", "fig17", "--t0-file", "/out/t0",
              "--record", "/out/plc.jsonl"]
    depends_on:
      gateway: {condition: service_started}

  serve:
    <<: *image
    # Time-shared (SPADER_REALTIME_PRIORITY 0, the service's default), unlike `spader cell`: on this engine (cgroup v1)
    # a container gets no real-time runtime unless dockerd runs with --cpu-rt-runtime, and SCHED_FIFO is refused even
    # with cap_add SYS_NICE. Where the engine grants it: cap_add [SYS_NICE], cpu_rt_runtime, SPADER_REALTIME_PRIORITY.
    command: ["serve", "--port", "8000", "--gateway-port", "5020"]
    environment:
      SPADER_TOKEN: "${SPADER_TOKEN:?set by make compose}"
    depends_on:
      gateway: {condition: service_started}

  human:
    <<: [*image, *out]
    command: ["human", "--url", "http://127.0.0.1:8000", "--scenario", "fig17", "--t0-file", "/out/t0"]
    environment:
      SPADER_TOKEN: "${SPADER_TOKEN}"  # read from the environment by `spader human`, never a command-line flag
      SPADER_LOG_LEVEL: WARNING  # not a line per request (100 a second) on the console
    depends_on:
      serve: {condition: service_started}

  task:
    <<: [*image, *out]
    command: ["cell", "--attach", "http://127.0.0.1:8000", "--scenario", "fig17", "--t0-file", "/out/t0",
              "--record", "/out/plc.jsonl", "--out", "/out"]
    environment:
      SPADER_TOKEN: "${SPADER_TOKEN}"
    depends_on:
      serve: {condition: service_started}
      plc: {condition: service_started}
      human: {condition: service_started}
