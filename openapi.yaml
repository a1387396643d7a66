openapi: 3.1.0
info:
  title: lgsf job service
  version: 0.1.0
  summary: Oriented normals, denoised clouds and meshes from noisy point clouds.
  description: |
    Upload a point cloud (PLY or XYZ) as a job; a worker overfits a small neural
    signed-distance field to it and writes the requested results. Every error is an
    RFC 9457 `application/problem+json` document with a stable `code`.
  license:
    name: MIT OR Apache-2.0
    identifier: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []
tags:
  - name: jobs
  - name: operations
  - name: dashboard
    description: >-
      The browser dashboard. Its page and assets hold no job data and answer without a
      token; the page reads every job through the API above with the token the tab was
      given (sent as `Authorization: Bearer`, events too, read with fetch).
paths:
  /jobs:
    post:
      tags: [jobs]
      operationId: createJob
      summary: Submit a point cloud.
      description: |
        The upload is streamed to disk, fsynced, parsed and checked before the job row is
        committed; `202` is sent only after both are durable. With an `Idempotency-Key`,
        the same key and the same body return the same job; the same key with another body
        is `422 idempotency_key_reused`.
      parameters:
        - name: Idempotency-Key
          in: header
          required: false
          schema: {type: string, minLength: 1, maxLength: 255}
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [file]
              properties:
                file:
                  type: string
                  contentMediaType: application/octet-stream
                  description: >-
                    PLY (ascii or binary), XYZ text, LAS or LAZ (coordinates kept in f64 as
                    integer x scale + offset; the scanner's attributes become vertex
                    properties), E57 (all scans merged in world coordinates by their poses,
                    with a `scan` property; invalid points left out) or PCD (ascii, binary,
                    binary_compressed; NaN points left out). The format is recognized by the
                    content's signature first, then the file name's extension. A truncated
                    or corrupt file is `422 malformed_cloud`, its detail naming the file and
                    the line, byte or point record.
                params:
                  type: string
                  contentMediaType: application/json
                  description: |
                    JSON object: `preset` (paper, default, fast, tiny), `tasks` (normals,
                    denoise, mesh) and any FitConfig field as an override, e.g. `viewpoint`
                    ([x, y, z]: where the scanner stood, in the cloud's coordinates; every
                    normal is turned to face it, for single captures of open surfaces;
                    without it, E57 scan poses and a PCD VIEWPOINT do the same unless
                    `orient_to_sensors` is false). `threads` is set
                    by the server (`--threads-per-job`). `init_from` (a job id) starts the
                    fit from that succeeded job's field (its `field.safetensors`, copied
                    when this job is accepted): for another capture of the same part in the
                    same frame, with the same architecture (`422 init_from_unavailable`
                    otherwise).
                  examples: ['{"tasks":["normals","mesh"],"preset":"fast"}']
                webhook:
                  type: string
                  format: uri
                  pattern: '^http://'
                  description: http:// URL that receives the job JSON (POST) once the job is terminal.
      responses:
        '202':
          description: Accepted (or the existing job for a repeated Idempotency-Key).
          headers:
            Location:
              schema: {type: string}
              description: /jobs/{id}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '408': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503':
          description: >-
            The queue is full (`queue_full`) or the server's storage is read-only
            (`storage_read_only`; nothing of the upload was kept); retry after the given seconds.
          headers:
            Retry-After:
              schema: {type: integer}
          content:
            application/problem+json:
              schema: {$ref: '#/components/schemas/Problem'}
        '507':
          description: The server is out of disk space (`insufficient_storage`; nothing of the upload was kept); retry after the given seconds.
          headers:
            Retry-After:
              schema: {type: integer}
          content:
            application/problem+json:
              schema: {$ref: '#/components/schemas/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
    get:
      tags: [jobs]
      operationId: listJobs
      summary: List jobs, newest first.
      parameters:
        - name: status
          in: query
          schema: {$ref: '#/components/schemas/Status'}
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 1000, default: 20}
        - name: from
          in: query
          description: Start at this job id (inclusive); pass the previous page's `next`.
          schema: {type: string}
      responses:
        '200':
          description: One page.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/JobList'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
  /jobs/{id}:
    parameters:
      - {$ref: '#/components/parameters/JobId'}
    get:
      tags: [jobs]
      operationId: getJob
      summary: One job, with its ended attempts.
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
    delete:
      tags: [jobs]
      operationId: deleteJob
      summary: Delete a terminal job and its files.
      responses:
        '204': {description: Deleted.}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
  /jobs/{id}/cancel:
    parameters:
      - {$ref: '#/components/parameters/JobId'}
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a job.
      description: |
        An enqueued job is canceled at once (`200`); a processing job is asked to stop and
        stops at its next training step (`202`, `cancel_requested: true`). Canceling a
        canceled job is `200`; a succeeded or failed one is `409 job_finished`.
      responses:
        '200':
          description: The job is canceled.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '202':
          description: The running fit was asked to stop.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
  /jobs/{id}/events:
    parameters:
      - {$ref: '#/components/parameters/JobId'}
      - name: Last-Event-ID
        in: header
        required: false
        description: Resume after this event id; a snapshot is sent only if the job changed since.
        schema: {type: string}
    get:
      tags: [jobs]
      operationId: jobEvents
      summary: Live job events (Server-Sent Events).
      description: |
        Events, each with an `id` (the job's event sequence number): `snapshot` (the whole
        job, first, unless `Last-Event-ID` is current), `status` (`{id, status, attempt,
        cancel_requested, started_at, error}` on each transition), `progress` (a Progress object, at most every
        progress interval), and a final `completed`, `failed` or `canceled` event with the
        whole job, after which the stream ends. Comments keep the connection alive.
      responses:
        '200':
          description: The event stream.
          content:
            text/event-stream:
              schema:
                type: object
                description: The data of each event, a JSON object (the job, a Progress or a status change, as above).
        '204': {description: The job is terminal and the client has seen its final event.}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
  /jobs/{id}/results/{name}:
    parameters:
      - {$ref: '#/components/parameters/JobId'}
      - name: name
        in: path
        required: true
        schema:
          type: string
          enum: [normals.ply, denoised.ply, mesh.ply, mesh.obj, field.safetensors, summary.json, preview.ply]
    get:
      tags: [jobs]
      operationId: getResult
      summary: Download a result file.
      description: >-
        normals.ply is the input cloud (binary PLY, input order and coordinates, every input
        vertex property) with outward unit normals nx ny nz and a float vertex property
        confidence in [0, 1]: the agreement of the cloud's visibility with each normal's sign
        (0.5 no evidence, towards 1 confirmed, towards 0 contradicted), and with
        outlier_removal (every preset but paper) a uchar vertex property outlier, 1 for the
        points left out of the fit as outliers (they keep the field's normal, confidence
        0.5, and are left out of denoised.ply). With a viewpoint or sensor positions,
        confidence is 0.5 + 0.5 |cos| of the angle between the normal and the line of
        sight. summary.json records outlier_points, orientation_source (field, viewpoint
        or sensors: what gave the signs), orientation_inverted (the whole cloud was turned outward), orientation_flipped
        (normals the visibility check flipped), mean_confidence, local_fit_points (normals
        whose direction came from a local plane fit rather than the field), jet_points
        (normals whose final direction is their adaptive jet's, or more than half of it
        where jet_blend weighs the jet against the field), blend_plane_points (normals
        that took more than half of the blend's third candidate, their local plane),
        stacked_layer_turns (normals
        turned because they pointed into a layer just in front of them that faces their
        way), parity_turns (normals turned because the parity of the cloud's layers in
        front of them, seen from many directions, said they faced the wrong way),
        lone_point_turns (normals turned because nearly all of their nearest
        points, trusted by the views, faced the other way), weak_field_turns (normals
        turned where the field's gradient is weak, to the sign of their layer grown
        out from where it is strong), zero_set_side_turns (normals turned last to face away
        from the zero set where the field merged a wall's two sides into one sheet), weak_share (the share of points where the first
        field's |grad f| is under weak_refit_floor), weak_refit (whether that share called
        for refits: weak_refits), weak_refit_kept (whether a refit's field, its signs
        agreeing better with one closed surface, gave the outputs), kept_refit (which refit
        did: eikonal, wider or wider_eikonal; null for the first field), fields_fitted (each
        field fitted, the first then every refit: refit, from_first_field (whether the refit
        started from the first field: weak_refit_warm_steps), weak_share,
        winding_ambiguity), kept_field (the index in fields_fitted of the field that gave
        the outputs),
        winding_ambiguity (mean distance of the oriented cloud's winding number from the
        nearer of 0 and 1 at probes away from the points; null without such probes),
        steps_run
        (training steps of all rounds together), stop_reason (max_iter, converged or
        time_budget, for the field's training) and rounds (each round's steps_run, max_iter,
        stop_reason and convergence checks). field.safetensors is the fitted field (float32
        tensors layer{l}.weight and layer{l}.bias; its metadata holds the format lgsf-field,
        the version, the architecture, the normalization of the cloud and its source), which
        another job can start from with `init_from`. preview.ply is what the dashboard's 3D
        view loads instead of a whole cloud: binary little-endian PLY, float32 x y z nx ny nz
        and a uchar vertex property layer, with at most 60,000 points of the input cloud and
        their normals (layer 0, evenly spread over the input order) followed by at most
        60,000 points of the denoised cloud (layer 1, only with the denoise task), centered:
        the header's `comment offset X Y Z` is what to add to get input coordinates back
        (float32 keeps georeferenced clouds exact only near the origin).
      responses:
        '200':
          description: The file.
          content:
            application/octet-stream:
              schema: {type: string, contentMediaType: application/octet-stream}
            model/obj:
              schema: {type: string}
            application/json:
              schema: {type: object}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
  /health:
    get:
      tags: [operations]
      operationId: health
      summary: Liveness, queue depth and busy workers (no authentication).
      security: [{}]
      responses:
        '200':
          description: The service is up.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Health'}
        '500': {$ref: '#/components/responses/Problem'}
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics (text exposition format 0.0.4).
      responses:
        '200':
          description: Metrics.
          content:
            text/plain:
              schema: {type: string}
        '401': {$ref: '#/components/responses/Problem'}
        '500': {$ref: '#/components/responses/Problem'}
  /openapi.yaml:
    get:
      tags: [operations]
      operationId: openapi
      summary: This document.
      security: [{}]
      responses:
        '200':
          description: OpenAPI 3.1 YAML.
          content:
            application/yaml:
              schema: {type: object, description: This document.}
  /:
    get:
      tags: [dashboard]
      operationId: dashboard
      summary: The dashboard's job list and upload form (an HTML page).
      security: [{}]
      responses:
        '200':
          description: The page, revalidated on every load (Cache-Control no-cache).
          content:
            text/html:
              schema: {type: string}
  /ui/jobs/{id}:
    parameters:
      - {$ref: '#/components/parameters/JobId'}
    get:
      tags: [dashboard]
      operationId: dashboardJob
      summary: The dashboard's page of one job (the same HTML page; the job is read through the API).
      security: [{}]
      responses:
        '200':
          description: The page.
          content:
            text/html:
              schema: {type: string}
  /ui/{version}/{file}:
    parameters:
      - name: version
        in: path
        required: true
        description: The assets' content version, as the page names it.
        schema: {type: string}
      - name: file
        in: path
        required: true
        schema: {type: string}
    get:
      tags: [dashboard]
      operationId: dashboardAsset
      summary: A module, the stylesheet or a file of the vendored three.js.
      description: >-
        Under the current version cached for a year (immutable), under another revalidated;
        an ETag answers If-None-Match with 304.
      security: [{}]
      responses:
        '200':
          description: The file.
          content:
            text/javascript:
              schema: {type: string}
            text/css:
              schema: {type: string}
            text/plain:
              schema: {type: string}
        '304': {description: Not modified (If-None-Match matched the ETag).}
        '404': {$ref: '#/components/responses/Problem'}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: Required when the server runs with LGSF_API_TOKENS.
  parameters:
    JobId:
      name: id
      in: path
      required: true
      schema: {type: string}
  responses:
    Problem:
      description: |
        Error. Codes: 400 `invalid_multipart`, `missing_file`, `duplicate_field`,
        `unknown_field`, `invalid_field`, `invalid_idempotency_key`, `invalid_query`;
        401 `unauthorized`; 404 `job_not_found`, `result_not_found`, `not_found`;
        405 `method_not_allowed`; 408 `upload_stalled`; 409 `job_not_finished`, `job_not_succeeded`,
        `job_finished`; 413 `upload_too_large`, `field_too_large`; 415
        `unsupported_format`, `multipart_required`; 422 `malformed_cloud`,
        `degenerate_cloud`, `too_many_points`, `invalid_params`, `invalid_webhook`,
        `init_from_unavailable`, `idempotency_key_reused`; 500 `internal_error`; 503 `queue_full`,
        `storage_read_only`; 507 `insufficient_storage`.
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
  schemas:
    Status:
      type: string
      enum: [enqueued, processing, succeeded, failed, canceled]
    Problem:
      type: object
      required: [type, title, status, detail, code]
      additionalProperties: false
      properties:
        type: {type: string, format: uri}
        title: {type: string}
        status: {type: integer}
        detail: {type: string}
        code: {type: string}
    Progress:
      type: object
      required: [stage, step, total_steps, loss, stop_reason]
      additionalProperties: false
      properties:
        stage:
          type: string
          enum: [sampling, fitting, inference, denoising, meshing]
        step:
          type: integer
          minimum: 0
          description: Steps run in this stage; while fitting, the branches of
            stop_on_convergence count too, so step can pass total_steps.
        total_steps:
          type: integer
          minimum: 0
          description: While fitting, the cap (max_iter); a fit that runs out of its time
            budget stops before it.
        loss: {type: [number, 'null']}
        stop_reason:
          description: Null while the field trains; then why its latest round of training
            ended (converged or time_budget when it stopped before total_steps, max_iter
            when it ran to the cap), on the last fitting report and every later one.
          type: [string, 'null']
          enum: [max_iter, converged, time_budget, null]
    Attempt:
      type: object
      required: [attempt, outcome, error, started_at, ended_at]
      additionalProperties: false
      properties:
        attempt: {type: integer, minimum: 1}
        outcome:
          type: string
          enum: [succeeded, failed, canceled, lost]
        error: {type: [string, 'null']}
        started_at: {type: [string, 'null'], format: date-time}
        ended_at: {type: string, format: date-time}
    Results:
      type: object
      description: URLs of the result files, present once the job succeeded.
      additionalProperties: false
      properties:
        normals: {type: string}
        denoised: {type: string}
        mesh: {type: string}
        mesh_obj: {type: string}
        field: {type: string}
        summary: {type: string}
        preview: {type: string}
    ResultBytes:
      type: object
      description: The size in bytes of each result file, by the same keys as results.
      additionalProperties: {type: [integer, 'null']}
    Job:
      type: object
      required: [id, status, attempt, max_attempts, params, input, progress, error, cancel_requested,
                 webhook, enqueued_at, started_at, finished_at, results, result_bytes]
      additionalProperties: false
      properties:
        id: {type: string, description: UUIDv7}
        status: {$ref: '#/components/schemas/Status'}
        attempt: {type: integer, minimum: 0, description: Attempts claimed so far.}
        max_attempts: {type: integer, minimum: 1}
        params: {type: object, description: The submitted params.}
        input:
          type: object
          required: [name, bytes, points]
          additionalProperties: false
          properties:
            name: {type: string}
            bytes: {type: integer}
            points: {type: integer}
        progress:
          oneOf:
            - {$ref: '#/components/schemas/Progress'}
            - {type: 'null'}
        error: {type: [string, 'null']}
        cancel_requested: {type: boolean}
        webhook: {type: [string, 'null']}
        enqueued_at: {type: string, format: date-time}
        started_at: {type: [string, 'null'], format: date-time, description: Start of the latest attempt.}
        finished_at: {type: [string, 'null'], format: date-time}
        results: {$ref: '#/components/schemas/Results'}
        result_bytes: {$ref: '#/components/schemas/ResultBytes'}
        attempts:
          type: array
          description: Ended attempts (GET /jobs/{id} only), the error history of a job.
          items: {$ref: '#/components/schemas/Attempt'}
    JobList:
      type: object
      required: [jobs, limit, next]
      additionalProperties: false
      properties:
        jobs:
          type: array
          items: {$ref: '#/components/schemas/Job'}
        limit: {type: integer}
        next: {type: [string, 'null'], description: Pass as `from` for the next page.}
    Health:
      type: object
      required: [status, queue_depth, workers, busy_workers, version]
      additionalProperties: false
      properties:
        status: {type: string, enum: [ok]}
        queue_depth: {type: integer}
        workers: {type: integer}
        busy_workers: {type: integer}
        version: {type: string}
