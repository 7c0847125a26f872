# The paper's experiment (configs/mug-sim.toml) under Docker: each component in its own container,
# running the command `agm up configs/mug-sim.toml` would run (tests/test_deploy.py keeps the two in step).
#
#   docker compose build          # where a registry answers: debian:bookworm-slim, then PyPI
#   tools/docker-build.sh         # where none does (CI): a debootstrap base and a local wheelhouse
#   docker compose up             # the robot models the room and finds the mug (about half a minute)
#   open http://127.0.0.1:8080/   # the live view (AGM_WEBVIEW_PORT picks another host port)
#
# The router is on the private network `agm` only (internal: no port on the host, no route out), so
# the operator tools run inside it, in any container of the stack:
#   docker compose exec router agm status -c configs/mug-sim.toml
#   docker compose exec router agm watch -c configs/mug-sim.toml
#   docker compose exec router agm demo --attach -c configs/mug-sim.toml   # wait for the mission, check it
#
# The executive's journal is the named volume agm-state: a second `up` resumes the model where it was
# (`docker compose down -v` removes it, to run the experiment from the beginning).  The checkout's
# configs/ and grammars/ are mounted read-only, so a changed grammar needs a restart, not a rebuild.
#
# Restarts: a component whose process dies (a crash, the OOM killer, kill -9) is restarted by its
# restart policy.  `docker kill` / `docker compose kill` / `stop` are an operator's stop, which Docker
# never undoes by itself (whatever the policy): `docker compose start NAME` brings it back, and it
# fetches the model and plan as it starts.  tests/test_compose.py does both.
#
# Health: each container's healthcheck asks the router whether the component's liveliness token is
# there (`agm status --alive NAME`), which is what the rest of the stack sees of it.

x-agm: &agm
  build:
    context: .
    args: {BASE: "${AGM_BASE_IMAGE:-debian:bookworm-slim}"}
  image: agm:latest
  working_dir: /app
  networks: [agm]
  environment:
    AGM_ZENOH_ENDPOINT: tcp/router:7447
    AGM_STATE_DIR: /state
  volumes: ["./configs:/app/configs:ro", "./grammars:/app/grammars:ro"]

x-health: &health
  interval: 30s
  timeout: 15s
  retries: 3
  start_period: 120s       # the sim's first frame takes seconds; failures before this do not count

x-after-router: &after-router
  router: {condition: service_healthy}

services:
  router:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.router", "configs/mug-sim.toml", "--name", "router"]
    labels: {agm.component: router, agm.role: router}
    restart: always
    environment:
      AGM_ZENOH_ENDPOINT: tcp/router:7447
      AGM_ZENOH_LISTEN: tcp/0.0.0.0:7447      # every interface of its container: the network agm only
      AGM_STATE_DIR: /state
    expose: ["7447"]
    healthcheck:
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "router"]
      interval: 3s           # the others start when it is healthy
      timeout: 15s
      retries: 20

  executive:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.executive", "configs/mug-sim.toml", "--name", "executive"]
    labels: {agm.component: executive, agm.role: executive}
    restart: on-failure
    depends_on: *after-router
    volumes: ["agm-state:/state", "./configs:/app/configs:ro", "./grammars:/app/grammars:ro"]
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "executive"]

  planner:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.planner", "configs/mug-sim.toml", "--name", "planner"]
    labels: {agm.component: planner, agm.role: planner}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "planner"]

  sim:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.sim", "configs/mug-sim.toml", "--name", "sim"]
    labels: {agm.component: sim, agm.role: sim}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "sim"]

  perception:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.perception", "configs/mug-sim.toml", "--name", "perception"]
    labels: {agm.component: perception, agm.role: perception}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "perception"]

  yaw:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.agents", "configs/mug-sim.toml", "--name", "yaw"]
    labels: {agm.component: yaw, agm.role: agent}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "yaw"]

  saccade:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.agents", "configs/mug-sim.toml", "--name", "saccade"]
    labels: {agm.component: saccade, agm.role: agent}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "saccade"]

  distance:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.agents", "configs/mug-sim.toml", "--name", "distance"]
    labels: {agm.component: distance, agm.role: agent}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "distance"]

  unknown:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.agents", "configs/mug-sim.toml", "--name", "unknown"]
    labels: {agm.component: unknown, agm.role: agent}
    restart: on-failure
    depends_on: *after-router
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "unknown"]

  webview:
    <<: *agm
    command: ["python", "-u", "-m", "agm_services.webview", "configs/mug-sim.toml", "--name", "webview"]
    labels: {agm.component: webview, agm.role: webview}
    restart: on-failure
    depends_on: *after-router
    networks: [agm, published]
    environment:
      AGM_ZENOH_ENDPOINT: tcp/router:7447
      AGM_STATE_DIR: /state
      AGM_WEBVIEW_HOST: 0.0.0.0       # inside its container; the host publishes it on 127.0.0.1 only
    ports: ["127.0.0.1:${AGM_WEBVIEW_PORT:-8080}:8080"]
    healthcheck:
      <<: *health
      test: ["CMD", "agm", "status", "-c", "configs/mug-sim.toml", "--alive", "webview"]

networks:
  agm:
    internal: true          # the stack's own: no route out, nothing published from it
  published: {}             # the live view's second network, through which its port reaches 127.0.0.1

volumes:
  agm-state: {}
