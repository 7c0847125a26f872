# The AGM runtime image: one image, one process per container (compose.yaml picks the component).
#   docker build -t agm .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY agm ./agm
COPY services ./services
COPY grammars ./grammars
COPY configs ./configs
RUN pip install . \
 && useradd --system --uid 10001 --home-dir /app --shell /usr/sbin/nologin agm \
 && mkdir -p /state && chown agm:agm /state
USER agm
# The router listens here; compose.yaml publishes it on the host.
EXPOSE 7447
CMD ["python", "-u", "-m", "services.router", "configs/mug-simagents.toml", "--name", "router"]
