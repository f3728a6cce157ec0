# A render cluster of containers on one host: one headless master and a
# scalable worker service on a private network. Build the image first (it
# pulls nothing):
#
#   docker/build-images.sh
#   openssl rand -hex 32 >rtrt-token && chmod 600 rtrt-token
#   RTRT_TOKEN_FILE=./rtrt-token docker-compose up --scale worker=4   # or `docker compose`
#   cat compose-out/stats.json                                       # at exit; last.png beside it
#   docker-compose down              # the scene cache volume stays; `down -v` removes it
#
# Settings come from the environment (defaults after ':-'):
#   RTRT_TOKEN_FILE   file holding the shared secret (required); it reaches the
#                     containers as a secret file, never in their environment
#   RTRT_SCENES_DIR   host folder mounted read-only at /scenes (./scenes/assets)
#   RTRT_SCENE        scene spec as the master sees it, e.g. /scenes/scenes.toml:conference
#   RTRT_WIDTH, RTRT_HEIGHT, RTRT_FRAMES, RTRT_COMPRESSION (lz4 | none)
#   RTRT_WORKER_THREADS  render threads per worker container (1)
#   RTRT_MASTER_ADDR  where workers connect (master:7878; relay:7878 with the relay)
#   RTRT_OUT_DIR      host folder for stats.json and last.png (./compose-out)
#   RTRT_IMAGE        image to run (rtrt:local)
#
# The workers keep the scene files the master sends in the `scene-cache`
# volume, shared by all of them and kept across `down` and `up`: a restarted
# cluster uploads nothing.
#
# Link shaping (100 Mbit/s, 1 Gbit/s) is applied from the host: see
# docker/shape-link.sh and BENCHMARKS.md. Added latency: the `relay` profile
# puts rtrt-relay between the workers and the master, RTRT_DELAY_MS each way:
#   RTRT_DELAY_MS=5 RTRT_MASTER_ADDR=relay:7878 docker-compose --profile relay up --scale worker=4
# Several hosts: deploy/stack.yml (Docker Swarm) and README.md.
x-rtrt: &rtrt
  image: ${RTRT_IMAGE:-rtrt:local}
  environment:
    RUST_LOG: ${RUST_LOG:-info}
  secrets: [rtrt_token]
  volumes:
    - ${RTRT_SCENES_DIR:-./scenes/assets}:/scenes:ro
  networks: [cluster]

services:
  master:
    <<: *rtrt
    entrypoint: ["rtrt-master"]
    command:
      - --listen=0.0.0.0:7878
      - --token-file=/run/secrets/rtrt_token
      - --headless
      - --scene=${RTRT_SCENE:-builtin:default}
      - --width=${RTRT_WIDTH:-512}
      - --height=${RTRT_HEIGHT:-512}
      - --frames=${RTRT_FRAMES:-300}
      - --compression=${RTRT_COMPRESSION:-lz4}
      - --stats-json=/out/stats.json
      - --out=/out/last.png
    volumes:
      - ${RTRT_SCENES_DIR:-./scenes/assets}:/scenes:ro
      - ${RTRT_OUT_DIR:-./compose-out}:/out

  worker:
    <<: *rtrt
    entrypoint: ["rtrt-worker"]
    command:
      - --master=${RTRT_MASTER_ADDR:-master:7878}
      - --token-file=/run/secrets/rtrt_token
      - --threads=${RTRT_WORKER_THREADS:-1}
      - --scenes-dir=/scenes
      - --cache-dir=/cache
    volumes:
      - ${RTRT_SCENES_DIR:-./scenes/assets}:/scenes:ro
      - scene-cache:/cache
    depends_on: [master]

  relay:
    <<: *rtrt
    profiles: [relay]
    entrypoint: ["rtrt-relay"]
    command:
      - --listen=0.0.0.0:7878
      - --to=master:7878
      - --delay-ms=${RTRT_DELAY_MS:-0}
    secrets: []

networks:
  # Private: the containers reach each other and nothing else.
  cluster:
    internal: true

volumes:
  scene-cache:

secrets:
  rtrt_token:
    file: ${RTRT_TOKEN_FILE:?set RTRT_TOKEN_FILE to a file holding the cluster's shared secret}
