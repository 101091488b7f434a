# One image for every service of the swarm: vehicle, companion and ground station.
#
#   docker build -t fixedwing-swarm .
#
# BASE_IMAGE: any Debian-like image with python3 (>= 3.11) and its venv module. Offline or
# behind a mirror, pass pip's own settings as build args, e.g.
#   --network host --build-arg PIP_NO_INDEX=1 --build-arg PIP_FIND_LINKS=http://127.0.0.1:8765/
# (they are pip environment variables during the install and are not kept in the image).
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}

ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
ARG PIP_FIND_LINKS
ARG PIP_NO_INDEX
ARG PIP_TRUSTED_HOST

ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PATH=/opt/swarm/bin:$PATH

# The dependencies first, from pyproject.toml alone, so a source change reuses this layer.
COPY pyproject.toml /tmp/src/
RUN python3 -m venv /opt/swarm \
    && /opt/swarm/bin/python -c "import tomllib; print('\n'.join(tomllib.load(open('/tmp/src/pyproject.toml', 'rb'))['project']['dependencies']))" > /tmp/requirements.txt \
    && /opt/swarm/bin/pip install --no-cache-dir --disable-pip-version-check -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt

# Then the package itself, installed once into that environment and shared by every service
# (.dockerignore keeps everything but these sources out of the build context).
COPY README.md /tmp/src/
COPY vehicle /tmp/src/vehicle
COPY companion /tmp/src/companion
COPY station /tmp/src/station
COPY gcs /tmp/src/gcs
COPY swarm /tmp/src/swarm
COPY jsbsim_models /tmp/src/jsbsim_models
RUN /opt/swarm/bin/pip install --no-cache-dir --disable-pip-version-check --no-deps /tmp/src \
    && rm -rf /tmp/src \
    && groupadd --system --gid 10001 swarm \
    && useradd --system --uid 10001 --gid swarm --home-dir /data --shell /usr/sbin/nologin swarm \
    && mkdir -p /data \
    && chown swarm:swarm /data

USER swarm
WORKDIR /data
# Ground station data (SQLite store, tlogs) lives here: mount a volume on it.
VOLUME ["/data"]
EXPOSE 8400
CMD ["swarm", "--help"]
