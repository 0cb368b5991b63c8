# A Kubernetes Indexed Job that renders an animation as N = 16 shards into one directory on a
# shared volume (a ReadWriteMany PersistentVolumeClaim: NFS, CephFS, EFS, Filestore, ...), then
# a second Job that encodes it. No Python needed: pod INDEX (0..N-1, $JOB_COMPLETION_INDEX) runs
#
#   softex animate /shared/scene.toml -o /shared/frames/ --shard $((INDEX + 1))/16 --resume
#
# The image: any image with the `softex` binary and ffmpeg (e.g. FROM rust, `cargo install --path
# crates/softex-cli`, `apt-get install ffmpeg`); put its name in both `image:` fields.
#
# First put the scene (and, for the encode Job, examples/farm/encode.sh) on the volume, at
# /shared/scene.toml and /shared/encode.sh (e.g. `kubectl cp` into any pod that mounts it). Then:
#
#   kubectl apply -f examples/farm/k8s-indexed-job.yaml          # the shards
#   kubectl wait --for=condition=complete --timeout=24h job/softex-frames
#   kubectl apply -f examples/farm/k8s-encode-job.yaml           # then the encode step
#
# Failures: a pod that fails or is evicted (preemption, a lost node) leaves every frame it finished
# (frame files are written atomically) and no partial frame; Kubernetes starts its index again
# (backoffLimitPerIndex, Kubernetes 1.29 and later; on older clusters use backoffLimit), and
# --resume renders only its shard's missing frames. An index that fails every try leaves the Job
# failed: fix the cause, `kubectl delete job softex-frames` and apply it again; --resume then
# renders only what is missing.
apiVersion: batch/v1
kind: Job
metadata:
  name: softex-frames
spec:
  completionMode: Indexed
  completions: 16 # N: keep equal to the N in --shard below
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: softex
          image: registry.example.com/softex:0.1.0
          command: ["sh", "-c"]
          args:
            - exec softex animate /shared/scene.toml -o /shared/frames/ --shard $((JOB_COMPLETION_INDEX + 1))/16 --resume
          env:
            - name: RAYON_NUM_THREADS # one render thread per CPU of the pod
              value: "4"
          resources:
            requests: { cpu: "4", memory: 4Gi }
            limits: { cpu: "4", memory: 4Gi }
          volumeMounts:
            - { name: shared, mountPath: /shared }
      volumes:
        - name: shared
          persistentVolumeClaim: { claimName: softex-shared }
