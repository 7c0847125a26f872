# configs/mug-simagents.toml under Docker: one service per component, the same commands `agm up` runs.
#   docker compose up --build          # then, from the host: agm status -c configs/mug-simagents.toml
# Every component connects to the router by its service name; the router listens on all interfaces
# inside its container and is published on the host's 7447. The executive's journal lives in the
# named volume agm-state (AGM_STATE_DIR), so it survives `docker compose down` / `up`.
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
    command: ["python", "-u", "-m", "services.router", "configs/mug-simagents.toml", "--name", "router"]
    labels: {agm.component: router, agm.role: router}
    restart: always
    environment:
      AGM_ZENOH_ENDPOINT: tcp/router:7447
      AGM_ZENOH_LISTEN: tcp/0.0.0.0:7447
      AGM_STATE_DIR: /state
    ports: ["7447:7447"]

  executive:
    <<: *agm
    command: ["python", "-u", "-m", "services.executive", "configs/mug-simagents.toml", "--name", "executive"]
    labels: {agm.component: executive, agm.role: executive}
    restart: on-failure
    depends_on: [router]
    volumes: ["agm-state:/state"]

  planner:
    <<: *agm
    command: ["python", "-u", "-m", "services.planner", "configs/mug-simagents.toml", "--name", "planner"]
    labels: {agm.component: planner, agm.role: planner}
    restart: on-failure
    depends_on: [router]

  navigator:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-simagents.toml", "--name", "navigator"]
    labels: {agm.component: navigator, agm.role: agent}
    restart: on-failure
    depends_on: [router]

  walls:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-simagents.toml", "--name", "walls"]
    labels: {agm.component: walls, agm.role: agent}
    restart: on-failure
    depends_on: [router]

  objects:
    <<: *agm
    command: ["python", "-u", "-m", "services.agents", "configs/mug-simagents.toml", "--name", "objects"]
    labels: {agm.component: objects, agm.role: agent}
    restart: on-failure
    depends_on: [router]

networks:
  agm: {}

volumes:
  agm-state: {}
