# The AGM image: one image, one component a container (compose.yaml says which).
#
#   docker compose build            # a machine with a registry: pulls debian:bookworm-slim, pip uses PyPI
#   tools/docker-build.sh           # a machine without one: a debootstrap base and a wheelhouse made here
#
# Three layers that change at different rates:
#   system   Debian packages (Python 3.11, Mesa, graphviz, the libraries open3d loads); changes with this file
#   deps     /opt/agm, a venv with the dependencies of agm-robotics[runtime,sim]; rebuilt only when
#            pyproject.toml's dependency lists change (the requirements stage below turns pyproject.toml
#            into a list, and only that list goes into the deps stage)
#   code     the agm-robotics wheel built from this checkout (agm, agm_services, agm_sim, grammars,
#            configs), with --no-deps: a code change rebuilds this layer and nothing else
ARG BASE=debian:bookworm-slim

FROM ${BASE} AS system
ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8 PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
# libusb-1.0-0, libgomp1, libgl1, libegl1: what open3d loads at import (libGL.so.1, libEGL.so.1);
# SAPIEN's camera renders on the CPU with Mesa's lavapipe, which must be Mesa >= 24: bookworm-backports
# (Debian 12's own Mesa 22 is too old for SAPIEN); graphviz: the live view draws models with dot.
RUN printf 'Types: deb\nURIs: http://deb.debian.org/debian\nSuites: bookworm-backports\nComponents: main\nSigned-By: %s\n' \
        /usr/share/keyrings/debian-archive-keyring.gpg > /etc/apt/sources.list.d/backports.sources \
 && apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-venv libusb-1.0-0 libgomp1 libgl1 libegl1 \
        graphviz \
 && apt-get install -y --no-install-recommends -t bookworm-backports mesa-vulkan-drivers libvulkan1 \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --create-home --home-dir /home/agm --shell /usr/sbin/nologin agm \
 && mkdir -p /app /state && chown agm:agm /state

FROM system AS requirements
COPY pyproject.toml tools/requirements.py /req/
RUN python3 /req/requirements.py /req/pyproject.toml runtime sim > /req/requirements.txt

FROM system AS deps
COPY --from=requirements /req/requirements.txt /deps/
# tools/docker-build.sh fills build/wheelhouse/ on the host; the glob copies its wheels, or nothing
# where there is none (LICENSE, which never changes, is there because a COPY whose only source
# matches nothing fails).  With wheels pip installs offline from them, without, from PyPI.
COPY LICENSE build/wheelhous[e] /deps/
RUN python3 -m venv /opt/agm \
 && if ls /deps/*.whl >/dev/null 2>&1; then src="--no-index --find-links /deps"; else src=""; fi \
 && /opt/agm/bin/pip install $src -r /deps/requirements.txt "setuptools>=77" \
 && rm -rf /deps /root/.cache

# The wheels stay behind in the deps stage; only the installed venv comes over.
FROM system
COPY --from=deps /opt/agm /opt/agm
ENV PATH=/opt/agm/bin:$PATH
COPY pyproject.toml README.md LICENSE /src/
COPY agm /src/agm
COPY services /src/services
COPY sim /src/sim
COPY grammars /src/grammars
COPY configs /src/configs
RUN pip install --no-deps --no-index --no-build-isolation /src \
 && cp -r /src/configs /src/grammars /app/ \
 && rm -rf /src
# compose.yaml mounts the checkout's configs/ and grammars/ over these copies; `docker run agm` alone
# runs the paper's experiment once in this one container (agm demo) and prints its report.
WORKDIR /app
USER agm
CMD ["agm", "demo"]
