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

# Checked every second (gating the start order), with the shell's builtins: a check as a Python process, one a
# second from each of three services, took CPU from the cell's own (the arm's measured response time grew).
x-health: &health
  interval: 1s
  retries: 60

x-out: &out
  volumes:
    - "${SPADER_OUT:-../out/compose}:/out"

services:
  gateway:
    <<: *image
    command: ["gateway", "--port", "5020"]
    healthcheck:
      test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/5020"]
      <<: *health

  plc:
    <<: [*image, *out]
    command: ["plc", "--gateway-port", "5020", "--scenario", "fig17", "--t0-file", "/out/t0",
              "--record", "/out/plc.jsonl"]
    depends_on:
      gateway: {condition: service_healthy}
    healthcheck:  # scanning: its flight record has rows
      test: ["CMD", "test", "-s", "/out/plc.jsonl"]
      <<: *health

  serve:
    <<: *image
    command: ["serve", "--port", "8000", "--gateway-port", "5020"]
    environment:
      SPADER_TOKEN: "${SPADER_TOKEN:?set by make compose}"
    depends_on:
      gateway: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8000 && printf 'GET /healthz HTTP/1.0\\r\\n\\r\\n' >&3 && head -c 12 <&3 | grep -q ' 200'"]
      <<: *health

  human:
    <<: [*image, *out]
    command: ["human", "--url", "http://127.0.0.1:8000", "--scenario", "fig17", "--t0-file", "/out/t0"]
    environment:
      SPADER_TOKEN: "${SPADER_TOKEN}"  # read from the environment by `spader human`, never a command-line flag
      SPADER_LOG_LEVEL: WARNING  # not a line per request (100 a second) on the console
    depends_on:
      serve: {condition: service_healthy}

  task:
    <<: [*image, *out]
    command: ["cell", "--attach", "http://127.0.0.1:8000", "--scenario", "fig17", "--t0-file", "/out/t0",
              "--record", "/out/plc.jsonl", "--out", "/out"]
    environment:
      SPADER_TOKEN: "${SPADER_TOKEN}"
    depends_on:
      serve: {condition: service_healthy}
      plc: {condition: service_healthy}
      human: {condition: service_started}
