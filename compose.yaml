# The paper's experiment (configs/mug-sim.toml) under Docker: one service per component, the same
# commands `agm up` runs.
#   docker compose up --build     # the robot models the room and finds the mug; then, from the host:
#   agm status -c configs/mug-sim.toml        agm watch -c configs/mug-sim.toml
#   open http://127.0.0.1:8080/   (the live view)
# Every component connects to the router by its service name; the router listens on all interfaces
# inside its container and is published on the host's 7447. The executive's journal lives in the
# named volume agm-state (AGM_STATE_DIR), so it survives `docker compose down` / `up` (remove the
# volume to start the experiment from the initial model again: `docker compose down -v`).
# Kill and restart components to test robustness: `docker compose kill unknown`, `... start unknown`.
# The simulated agents' stack (no SAPIEN): configs/mug-simagents.toml with `agm up`.
# tests/test_deploy.py checks that this file and the settings file name the same components,
# roles, commands and restart policies.
name: agm-mug

x-agm: &agm
  build: .
  image: agm:latest
  working_dir: /app
  networks: [agm]
  environment:
    AGM_ZENOH_ENDPOINT: tcp/router:7447
    AGM_STATE_DIR: /state

services:
  router:
    <<: *agm
    command: ["python", "-u", "-m", "services.router", "configs/mug-sim.toml", "--name", "router"]
    labels: {agm.component: router, agm.role: router}
    restart: always
    environment:
      AGM_ZENOH_ENDPOINT: tcp/router:7447
      AGM_ZENOH_LISTEN: tcp/0.0.0.0:7447
      AGM_STATE_DIR: /state
    ports: ["7447:7447"]

  executive:
    <<: *agm
    command: ["python", "-u", "-m", "services.executive", "configs/mug-sim.toml", "--name", "executive"]
    labels: {agm.component: executive, agm.role: executive}
    restart: on-failure
    depends_on: [router]
    volumes: ["agm-state:/state"]

  planner:
    <<: *agm
    command: ["python", "-u", "-m", "services.planner", "configs/mug-sim.toml", "--name", "planner"]
    labels: {agm.component: planner, agm.role: planner}
    restart: on-failure
    depends_on: [router]

  sim:
    <<: *agm
    command: ["python", "-u", "-m", "services.sim", "configs/mug-sim.toml", "--name", "sim"]
    labels: {agm.component: sim, agm.role: sim}
    restart: on-failure
    depends_on: [router]

  perception:
    <<: *agm
    command: ["python", "-u", "-m", "services.perception", "configs/mug-sim.toml", "--name", "perception"]
    labels: {agm.component: perception, agm.role: perception}
    restart: on-failure
    depends_on: [router]

  yaw:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-sim.toml", "--name", "yaw"]
    labels: {agm.component: yaw, agm.role: agent}
    restart: on-failure
    depends_on: [router]

  saccade:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-sim.toml", "--name", "saccade"]
    labels: {agm.component: saccade, agm.role: agent}
    restart: on-failure
    depends_on: [router]

  distance:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-sim.toml", "--name", "distance"]
    labels: {agm.component: distance, agm.role: agent}
    restart: on-failure
    depends_on: [router]

  unknown:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-sim.toml", "--name", "unknown"]
    labels: {agm.component: unknown, agm.role: agent}
    restart: on-failure
    depends_on: [router]

  webview:
    <<: *agm
    command: ["python", "-u", "-m", "services.webview", "configs/mug-sim.toml", "--name", "webview"]
    labels: {agm.component: webview, agm.role: webview}
    restart: on-failure
    depends_on: [router]
    environment:
      AGM_ZENOH_ENDPOINT: tcp/router:7447
      AGM_STATE_DIR: /state
      AGM_WEBVIEW_HOST: 0.0.0.0       # inside the container; published on the host's 8080 only
    ports: ["127.0.0.1:8080:8080"]

networks:
  agm: {}

volumes:
  agm-state: {}
