"""The dataset job (`s3dsg synth generate`) and its contact sheet."""
