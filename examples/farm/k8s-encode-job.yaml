# The encode step after k8s-indexed-job.yaml has completed: one pod that encodes /shared/frames
# into /shared/scene.mp4 with softex animate's settings (the commands of examples/farm/encode.sh;
# 24: the scene's fps). The same image and volume as the shards.
apiVersion: batch/v1
kind: Job
metadata:
  name: softex-encode
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: encode
          image: registry.example.com/softex:0.1.0
          command: ["bash", "/shared/encode.sh", "/shared/frames", "/shared/scene.mp4", "24"]
          resources:
            requests: { cpu: "4", memory: 2Gi }
          volumeMounts:
            - { name: shared, mountPath: /shared }
      volumes:
        - name: shared
          persistentVolumeClaim: { claimName: softex-shared }
