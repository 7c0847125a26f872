# The AGM runtime image: one image, one process per container (compose.yaml picks the component).
#   docker build -t agm .
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
# open3d needs libusb; SAPIEN's camera renders on the CPU with Mesa's lavapipe (the
# bookworm-backports Mesa: Debian 12's own is too old for SAPIEN); graphviz draws models.
RUN sed -i 's/^Suites: bookworm bookworm-updates$/Suites: bookworm bookworm-updates bookworm-backports/' \
        /etc/apt/sources.list.d/debian.sources \
 && apt-get update \
 && apt-get install -y --no-install-recommends libusb-1.0-0 libgomp1 graphviz \
 && apt-get install -y --no-install-recommends -t bookworm-backports mesa-vulkan-drivers libvulkan1 \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY agm ./agm
COPY services ./services
COPY sim ./sim
COPY grammars ./grammars
COPY configs ./configs
RUN pip install . \
 && useradd --system --uid 10001 --home-dir /app --shell /usr/sbin/nologin agm \
 && mkdir -p /state && chown agm:agm /state
USER agm
# The router listens here; compose.yaml publishes it on the host.
EXPOSE 7447
CMD ["python", "-u", "-m", "services.router", "configs/mug-sim.toml", "--name", "router"]
