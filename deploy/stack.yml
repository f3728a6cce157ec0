# The render cluster on Docker Swarm: one headless master on the node
# labelled `rtrt.master=true`, workers on every node, on one overlay network.
#
#   docker swarm init                                  # on the first node; `join` on the others
#   docker node update --label-add rtrt.master=true NODE
#   openssl rand -hex 32 | docker secret create rtrt_token -
#   docker/save-image.sh --ssh user@node2 user@node3   # the image on every node, no registry
#   docker stack deploy -c deploy/stack.yml rtrt
#   docker service logs -f rtrt_master                 # the master's stats, once a second
#   docker service scale rtrt_worker=6                 # while it renders
#   docker stack rm rtrt                               # the cache volumes stay
#
# README.md ("Running on several machines") walks through it, with the
# master's window on a machine with a display. Settings come from the
# environment of `docker stack deploy` (defaults after ':-'):
#   RTRT_IMAGE        image on every node (rtrt:local; docker/build-images.sh)
#   RTRT_SCENE        scene spec as the master sees it (builtin:default), e.g.
#                     /scenes/scenes.toml:conference with RTRT_SCENES_DIR
#   RTRT_SCENES_DIR   folder on the master's node mounted at /scenes (an empty
#                     folder of the image when unset); workers need no copy:
#                     the master sends the files once per node (scene cache)
#   RTRT_WIDTH, RTRT_HEIGHT, RTRT_COMPRESSION (lz4 | none)
#   RTRT_PORT         port the master publishes on its node (7878)
#   RTRT_OUT_DIR      folder on the master's node for stats.json and last.png,
#                     written when the master stops (the `out` volume when unset)
#   RTRT_TOKEN_SECRET name of the Docker secret holding the token (rtrt_token)
#   RTRT_MASTER_ADDR  where workers connect (master:7878, the stack's master);
#                     HOST:PORT of a master outside the swarm, e.g. one with a window
#
# Workers run with all the cores of their node by default. One per node:
# change the worker's `mode: replicated` and `replicas:` below to
# `mode: global`. Encrypted overlay (IPsec between nodes): uncomment
# `encrypted` under `networks:` below (README.md: costs and ports).
#
# Older `docker stack deploy` refuses a file without `version:`.
version: "3.8"

x-image: &image ${RTRT_IMAGE:-rtrt:local}

services:
  master:
    image: *image
    entrypoint: ["rtrt-master"]
    command:
      - --listen=0.0.0.0:7878
      - --token-file=/run/secrets/rtrt_token
      - --headless
      - --scene=${RTRT_SCENE:-builtin:default}
      - --width=${RTRT_WIDTH:-512}
      - --height=${RTRT_HEIGHT:-512}
      - --compression=${RTRT_COMPRESSION:-lz4}
      - --stats-json=/out/stats.json
      - --out=/out/last.png
      - --health-file=/tmp/healthy
    environment:
      RUST_LOG: info
    secrets: [rtrt_token]
    ports:
      # Published on the master's node only (no routing mesh): workers outside
      # the swarm, and a windowed master's relay, connect to NODE:7878.
      - target: 7878
        published: ${RTRT_PORT:-7878}
        protocol: tcp
        mode: host
    volumes:
      - ${RTRT_SCENES_DIR:-scenes}:/scenes:ro
      - ${RTRT_OUT_DIR:-out}:/out
    networks: [cluster]
    healthcheck:
      # The master refreshes the file every second while its loop runs.
      test: ["CMD", "rtrt-worker", "health", "/tmp/healthy", "--max-age=5"]
      interval: 5s
      timeout: 3s
      retries: 3
      start_period: 60s
    deploy:
      replicas: 1
      # Workers find the master's task by DNS, not through a virtual IP:
      # no IPVS between them (its idle timeout cuts long-lived connections,
      # and some kernels have none), and the master sees the workers' own
      # addresses.
      endpoint_mode: dnsrr
      placement:
        constraints: [node.labels.rtrt.master == true]
      restart_policy:
        # A master that finished its frames (exit 0) stays finished.
        condition: on-failure
        delay: 5s
      update_config:
        # The port is bound on the node: the old master must go first.
        order: stop-first

  worker:
    image: *image
    entrypoint: ["rtrt-worker"]
    command:
      - --master=${RTRT_MASTER_ADDR:-master:7878}
      - --token-file=/run/secrets/rtrt_token
      - --cache-dir=/cache
      - --health-file=/tmp/healthy
      # Keep trying while the master restarts or moves.
      - --retry-for=600
    environment:
      RUST_LOG: info
    secrets: [rtrt_token]
    volumes:
      # One volume per node, shared by the node's workers and kept across
      # `docker stack rm`: a restarted or rescheduled worker uploads nothing.
      - cache:/cache
    networks: [cluster]
    healthcheck:
      # Refreshed every second while the worker is in touch with a master.
      test: ["CMD", "rtrt-worker", "health", "/tmp/healthy", "--max-age=5"]
      interval: 5s
      timeout: 3s
      retries: 3
      start_period: 60s
    deploy:
      mode: replicated
      replicas: 2
      endpoint_mode: dnsrr
      restart_policy:
        condition: any
        delay: 2s
      update_config:
        # Rolling: one worker at a time, the new one up before the old goes.
        parallelism: 1
        order: start-first
        failure_action: rollback

networks:
  cluster:
    driver: overlay
    # attachable: true lets `docker run --network rtrt_cluster` join a worker by hand.
    attachable: true
    # driver_opts:
    #   encrypted: "true"

volumes:
  cache:
  out:
  # Stands in for RTRT_SCENES_DIR when it is unset (an empty folder).
  scenes:

secrets:
  rtrt_token:
    # Made before deploying: `docker secret create rtrt_token FILE` (or - for stdin).
    external: true
    name: ${RTRT_TOKEN_SECRET:-rtrt_token}
